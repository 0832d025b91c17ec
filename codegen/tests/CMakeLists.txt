# The generator's own graphs, generated at build time and tested as a user
# links them: accuracy against numpy, zero heap in run(), init() hoisting,
# out-of-range indices counted; and generation-time errors.
set(models "${CMAKE_CURRENT_BINARY_DIR}/models")
set(model_files attention.onnx attention.json unsupported.onnx unknown_attribute.onnx dynamic.onnx
                sized_constant.onnx sized_constant.json)
list(TRANSFORM model_files PREPEND "${models}/" OUTPUT_VARIABLE model_outputs)
add_custom_command(
  OUTPUT ${model_outputs}
  COMMAND "${I2X_PYTHON}" "${CMAKE_CURRENT_SOURCE_DIR}/make_test_models.py" "${models}"
  DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/make_test_models.py"
  COMMENT "codegen test graphs"
  VERBATIM)

i2x_generate_model(attention_model ONNX "${models}/attention.onnx" CARD "${models}/attention.json"
                   NAMESPACE i2x::test_models CLASS Attention
                   # the weights go through the .incbin blob, as a real model's do
                   EXTRA_ARGS --blob-threshold 0)
if(TARGET attention_model)
  i2x_test(codegen_generated_model_test SOURCES generated_model_test.cc DEPS attention_model i2x_kernels i2x_allocation_counter
           LABELS unit)
  target_compile_definitions(codegen_generated_model_test PRIVATE I2X_TEST_MODELS="${models}")
endif()

if(TARGET i2x_codegen)
  i2x_test(codegen_generate_test SOURCES generate_test.cc
           DEPS i2x_codegen nlohmann_json::nlohmann_json LABELS unit)
  target_compile_definitions(codegen_generate_test PRIVATE I2X_TEST_MODELS="${models}")
  add_custom_target(codegen_test_models DEPENDS ${model_outputs})
  add_dependencies(codegen_generate_test codegen_test_models)
endif()

# The command line refuses a quantization-parameter file of another ONNX file:
# the committed model's parameters with the attention test graph.
if(TARGET i2x-codegen)
  add_test(NAME codegen_quant_refuses_another_onnx
           COMMAND i2x-codegen --onnx "${models}/attention.onnx" --card "${models}/attention.json"
                   --quant "${CMAKE_SOURCE_DIR}/models/i2xtraj-rt/quant_params.json"
                   --out-dir "${CMAKE_CURRENT_BINARY_DIR}/quant_refused" --name refused)
  set_tests_properties(codegen_quant_refuses_another_onnx PROPERTIES LABELS unit TIMEOUT 60
    PASS_REGULAR_EXPRESSION "quantization parameters .* do not match .*attention.onnx: their onnx_sha256")
endif()

# The committed model at 16 agents and at the card's 256 (--dim): same outputs
# for the present agents, one weights blob.
foreach(n 16 256)
  i2x_generate_model(i2xtraj_rt_resized_n${n}
    ONNX ${CMAKE_SOURCE_DIR}/models/i2xtraj-rt/i2xtraj_rt.onnx
    CARD ${CMAKE_SOURCE_DIR}/models/i2xtraj-rt/model_card.json
    NAMESPACE i2x::test_models CLASS I2xTrajRtN${n}
    DIMS N_max=${n})
endforeach()
if(TARGET i2xtraj_rt_resized_n16)
  i2x_test(codegen_resized_model_test SOURCES resized_model_test.cc
           DEPS i2xtraj_rt_resized_n16 i2xtraj_rt_resized_n256 i2x_golden_tensors LABELS golden)
endif()

# The exporter checks a graph against model/i2xtraj/onnx_ops.py's op list: it
# must be the generator's own (--list-ops, from the op records).
if(TARGET i2x-codegen)
  add_test(NAME codegen_op_list_matches_exporter
           COMMAND "${I2X_PYTHON}" "${CMAKE_CURRENT_SOURCE_DIR}/check_op_list.py"
                   "$<TARGET_FILE:i2x-codegen>" "${CMAKE_SOURCE_DIR}/model")
  set_tests_properties(codegen_op_list_matches_exporter PROPERTIES LABELS unit TIMEOUT 60)
endif()
# The family is compared with ONNX Runtime on the build host only: a cross
# build would generate and compile it for nothing.
if(NOT CMAKE_CROSSCOMPILING)
  add_subdirectory(foreign)
endif()
