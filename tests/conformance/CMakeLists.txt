# ONNX's backend node tests for every operator i2x-codegen supports, generated
# at build time from Debian's python3-onnx, all compiled into one test binary.
set(conf "${CMAKE_CURRENT_BINARY_DIR}")
set(host_codegen "${I2X_CODEGEN_COMMAND}")
if(NOT host_codegen)
  return()
endif()

add_custom_command(
  OUTPUT "${conf}/node/.stamp"
  COMMAND "${I2X_PYTHON}" -c "import numpy as np; np.float=float; np.int=int; np.bool=bool; np.object=object; import sys; from onnx.backend.test.cmd_tools import main; sys.argv=['generate-data','generate-data','-o','${conf}/onnx']; main()"
  COMMAND ${CMAKE_COMMAND} -E make_directory "${conf}/node"
  COMMAND ${CMAKE_COMMAND} -E touch "${conf}/node/.stamp"
  COMMENT "ONNX backend node tests (generate-data)"
  VERBATIM)
add_custom_command(
  OUTPUT "${conf}/ops.txt"
  COMMAND ${host_codegen} --list-ops > "${conf}/ops.txt"
  DEPENDS ${host_codegen}
  COMMENT "i2x-codegen --list-ops")
add_custom_command(
  OUTPUT "${conf}/prepared/list.txt" "${conf}/prepared/manifest.json"
  COMMAND "${I2X_PYTHON}" "${CMAKE_CURRENT_SOURCE_DIR}/prepare.py" --data "${conf}/onnx/node"
          --ops "${conf}/ops.txt" --out "${conf}/prepared"
  DEPENDS "${conf}/node/.stamp" "${conf}/ops.txt" "${CMAKE_CURRENT_SOURCE_DIR}/prepare.py"
  COMMENT "select and prepare conformance cases"
  VERBATIM)

i2x_generate_batch(i2x_conformance_models LIST "${conf}/prepared/list.txt" SHARDS 8)
add_library(i2x_conformance_check STATIC conformance_check.cc)
target_include_directories(i2x_conformance_check PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(i2x_conformance_check PUBLIC i2x_conformance_models)
i2x_warnings(i2x_conformance_check)

i2x_test(conformance_test SOURCES conformance_test.cc DEPS i2x_conformance_check LABELS golden)
if(TARGET conformance_test)
  target_compile_definitions(conformance_test PRIVATE I2X_CONFORMANCE_CASES="${conf}/prepared/cases")
endif()

if(CMAKE_CROSSCOMPILING)
  return()
endif()
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
add_executable(conformance_report conformance_report.cc)
target_link_libraries(conformance_report PRIVATE i2x_conformance_check fmt::fmt nlohmann_json::nlohmann_json)
i2x_warnings(conformance_report)
add_custom_target(conformance_table
  COMMAND conformance_report "${conf}/prepared/cases" "${conf}/prepared/manifest.json"
          "${CMAKE_CURRENT_SOURCE_DIR}/SUPPORTED_OPS.md"
  DEPENDS conformance_report
  COMMENT "tests/conformance/SUPPORTED_OPS.md"
  VERBATIM)
