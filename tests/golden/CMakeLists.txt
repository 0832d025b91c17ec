# The committed model, generated at build time by i2x-codegen, against the
# exporter's golden outputs.
i2x_generate_model(i2xtraj_rt
  ONNX ${CMAKE_SOURCE_DIR}/models/i2xtraj-rt/i2xtraj_rt.onnx
  CARD ${CMAKE_SOURCE_DIR}/models/i2xtraj-rt/model_card.json
  NAMESPACE i2x::models CLASS I2xTrajRt)
if(TARGET i2xtraj_rt)
  i2x_test(i2xtraj_rt_golden_test SOURCES i2xtraj_rt_golden_test.cc
           DEPS i2xtraj_rt i2x_allocation_counter i2x_golden_tensors LABELS golden)
endif()
