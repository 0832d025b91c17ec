# The foreign-export family (export_family.py: GATv2 written four ways, a
# TransformerEncoderLayer, an MLP with LayerNorm), exported from PyTorch at
# build time, generated, compiled, and compared with ONNX Runtime in a test.
set(family "${CMAKE_CURRENT_BINARY_DIR}/family")
set(members gat_exporter gat_heads_keys gat_heads_where gat_keepdim transformer mlp_layernorm)
set(family_outputs "${family}/members.txt")
foreach(m ${members})
  list(APPEND family_outputs "${family}/${m}.onnx" "${family}/${m}.json")
endforeach()
add_custom_command(
  OUTPUT ${family_outputs}
  COMMAND "${I2X_PYTHON}" "${CMAKE_CURRENT_SOURCE_DIR}/export_family.py" "${family}"
  DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/export_family.py"
  COMMENT "foreign-export family (torch.onnx)"
  VERBATIM)

set(member_targets "")
foreach(m ${members})
  i2x_generate_model(foreign_${m} ONNX "${family}/${m}.onnx" CARD "${family}/${m}.json"
                     NAMESPACE i2x::foreign::${m} CLASS Model
                     # the weights through the .incbin blob (its byproduct then exists), as a real model's
                     EXTRA_ARGS --blob-threshold 0)
  list(APPEND member_targets foreign_${m})
endforeach()
if(NOT TARGET foreign_gat_exporter)
  return()
endif()

add_library(i2x_foreign_family STATIC family.cc)
target_include_directories(i2x_foreign_family PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(i2x_foreign_family PUBLIC ${member_targets})
i2x_warnings(i2x_foreign_family)

add_executable(foreign_family_run family_run.cc)
target_link_libraries(foreign_family_run PRIVATE i2x_foreign_family)
i2x_warnings(foreign_family_run)

if(I2X_BUILD_TESTS AND NOT CMAKE_CROSSCOMPILING)
  add_test(NAME codegen_foreign_family
           COMMAND "${I2X_PYTHON}" "${CMAKE_CURRENT_SOURCE_DIR}/compare_family.py" --family "${family}"
                   --runner "$<TARGET_FILE:foreign_family_run>" --build "${CMAKE_CURRENT_BINARY_DIR}")
  set_tests_properties(codegen_foreign_family PROPERTIES LABELS "unit;foreign" TIMEOUT 120)
endif()
