# The committed models, generated at build time by i2x-codegen from their ONNX
# file and model card (codegen/GenerateModel.cmake). Added after codegen and
# before runtime, so the runtime's executable links the generated class; a
# cross build without a host generator (I2X_HOST_CODEGEN) gets no model target
# and the runtime builds with the constant-velocity predictor only.
i2x_generate_model(i2xtraj_rt
  ONNX ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/i2xtraj_rt.onnx
  CARD ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/model_card.json
  NAMESPACE i2x::models CLASS I2xTrajRt)
