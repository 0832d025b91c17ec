# The committed models, generated at build time by i2x-codegen from their ONNX
# file and model card (codegen/GenerateModel.cmake). Added after codegen and
# before runtime, so the runtime's executable links the generated class; a
# cross build without a host generator (I2X_HOST_CODEGEN) gets no model target
# and the runtime builds with the constant-velocity predictor only.
i2x_generate_model(i2xtraj_rt
  ONNX ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/i2xtraj_rt.onnx
  CARD ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/model_card.json
  NAMESPACE i2x::models CLASS I2xTrajRt)

# The same model at fewer agents, from the same ONNX file and one shared weights
# blob: the runtime runs the smallest that holds the agents present each cycle
# (runtime/model_predictor.h), the benchmarks time each size. The re-sized ONNX
# files go beside them so the peers (bench/peers.py) run the very same graphs.
set(I2X_MODEL_SMALLER_SIZES 16 64 128 CACHE INTERNAL "")
foreach(n ${I2X_MODEL_SMALLER_SIZES})
  i2x_generate_model(i2xtraj_rt_n${n}
    ONNX ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/i2xtraj_rt.onnx
    CARD ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/model_card.json
    NAMESPACE i2x::models CLASS I2xTrajRtN${n}
    DIMS N_max=${n}
    WRITE_ONNX ${CMAKE_CURRENT_BINARY_DIR}/i2xtraj_rt_n${n}.onnx)
endforeach()

# i2xtraj_rt_sizes.h: every size, ascending, for GeneratedModelPredictor<...>.
if(TARGET i2xtraj_rt)
  set(I2X_MODEL_INCLUDES "#include \"i2xtraj_rt.h\"\n")
  set(classes "")
  foreach(n ${I2X_MODEL_SMALLER_SIZES})
    string(APPEND I2X_MODEL_INCLUDES "#include \"i2xtraj_rt_n${n}.h\"\n")
    list(APPEND classes "I2xTrajRtN${n}")
  endforeach()
  list(APPEND classes I2xTrajRt)
  list(JOIN classes ", " I2X_MODEL_CLASSES)
  configure_file(i2xtraj_rt_sizes.h.in "${CMAKE_CURRENT_BINARY_DIR}/include/i2xtraj_rt_sizes.h")
  add_library(i2xtraj_rt_sizes INTERFACE)
  target_include_directories(i2xtraj_rt_sizes INTERFACE "${CMAKE_CURRENT_BINARY_DIR}/include")
  target_link_libraries(i2xtraj_rt_sizes INTERFACE i2xtraj_rt)
  foreach(n ${I2X_MODEL_SMALLER_SIZES})
    target_link_libraries(i2xtraj_rt_sizes INTERFACE i2xtraj_rt_n${n})
  endforeach()
endif()
