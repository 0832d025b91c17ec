# The host code generator (ONNX + model card -> static C++) and
# i2x_generate_model(), which runs it at build time. A cross build runs a
# generator built natively before (I2X_HOST_CODEGEN).
if(CMAKE_CROSSCOMPILING)
  if(NOT I2X_HOST_CODEGEN OR NOT EXISTS "${I2X_HOST_CODEGEN}")
    message(WARNING "I2X_HOST_CODEGEN (${I2X_HOST_CODEGEN}) does not exist: build host-release's "
                    "i2x-codegen first; generated models are skipped")
    set(I2X_CODEGEN_COMMAND "" CACHE INTERNAL "")
  else()
    set(I2X_CODEGEN_COMMAND "${I2X_HOST_CODEGEN}" CACHE INTERNAL "")
  endif()
else()
  find_package(Protobuf REQUIRED)  # ONNX's targets name protobuf::libprotobuf
  find_package(ONNX REQUIRED)
  find_package(fmt REQUIRED)
  find_package(nlohmann_json REQUIRED)
  find_package(OpenSSL REQUIRED)  # SHA-256 of the ONNX file against the model card
  i2x_library(i2x_codegen
    SOURCES src/ir.cc src/onnx_import.cc src/passes.cc src/rewrite_matmul.cc src/canonicalize_attention.cc src/fuse_dot_product_attention.cc
 src/fuse_attention.cc src/planner.cc src/emit.cc
            src/generate.cc
            # one file per operator family, one registration record per operator
            src/ops/registry.cc src/ops/common.cc src/ops/elementwise.cc src/ops/matmul.cc
            src/ops/normalization.cc src/ops/reduce.cc src/ops/indexing.cc src/ops/movement.cc
            src/ops/views.cc src/ops/shape.cc src/ops/attention.cc src/ops/quantized.cc
            src/quantize.cc
    PUBLIC_DEPS i2x_kernels fmt::fmt
    DEPS onnx_proto nlohmann_json::nlohmann_json OpenSSL::Crypto)
  add_executable(i2x-codegen src/main.cc)
  target_link_libraries(i2x-codegen PRIVATE i2x_codegen)
  i2x_warnings(i2x-codegen)
  set(I2X_CODEGEN_COMMAND "$<TARGET_FILE:i2x-codegen>" CACHE INTERNAL "")
  i2x_test(codegen_planner_test SOURCES src/planner_test.cc DEPS i2x_codegen LABELS unit)
  i2x_test(codegen_ops_test SOURCES src/ops/registry_test.cc DEPS i2x_codegen LABELS unit)
endif()

include(${CMAKE_CURRENT_SOURCE_DIR}/GenerateModel.cmake)

# Test graphs and their tests: not in builds without tests (e.g. the fuzz build).
if(I2X_BUILD_TESTS)
  add_subdirectory(tests)
endif()
