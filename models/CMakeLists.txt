# The committed models, generated at build time by i2x-codegen from their ONNX
# file and model card (codegen/GenerateModel.cmake). Added after codegen and
# before runtime, so the runtime's executable links the generated class; a
# cross build without a host generator (I2X_HOST_CODEGEN) gets no model target
# and the runtime builds with the constant-velocity predictor only.
i2x_generate_model(i2xtraj_rt
  ONNX ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/i2xtraj_rt.onnx
  CARD ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/model_card.json
  NAMESPACE i2x::models CLASS I2xTrajRt)

# The sizes the board profile asks for (I2X_MODEL_SIZES, cmake/I2xBoard.cmake),
# from the same ONNX file and one shared weights blob: the runtime runs the
# smallest that holds the agents present each cycle (runtime/model_predictor.h),
# the benchmarks time each size. The card's own size is i2xtraj_rt above; every
# other is i2xtraj_rt_n<N> (--dim N_max=N), its re-sized ONNX file beside it so
# the peers (bench/peers.py) run the very same graphs.
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/model_card.json card_text)
string(JSON I2X_MODEL_CARD_N_MAX GET "${card_text}" sizes N_max)
set(I2X_MODEL_CARD_N_MAX ${I2X_MODEL_CARD_N_MAX} CACHE INTERNAL "")
set(targets "")
set(classes "")
foreach(n ${I2X_MODEL_SIZES})
  if(n EQUAL I2X_MODEL_CARD_N_MAX)
    list(APPEND targets i2xtraj_rt)
    list(APPEND classes I2xTrajRt)
    continue()
  endif()
  i2x_generate_model(i2xtraj_rt_n${n}
    ONNX ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/i2xtraj_rt.onnx
    CARD ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/model_card.json
    NAMESPACE i2x::models CLASS I2xTrajRtN${n}
    DIMS N_max=${n}
    WRITE_ONNX ${CMAKE_CURRENT_BINARY_DIR}/i2xtraj_rt_n${n}.onnx)
  list(APPEND targets i2xtraj_rt_n${n})
  list(APPEND classes I2xTrajRtN${n})
endforeach()
set(I2X_MODEL_SIZE_TARGETS ${targets} CACHE INTERNAL "")

# The fixed-point model (issue 19) from the same ONNX file and quant/'s
# parameter file, at every size the float one has: i2xtraj_rt_fixed
# (I2xTrajRtFixed) at the card's N_max, i2xtraj_rt_fixed_n<N> otherwise. Same
# init()/run() API, its own kScratchBytes (smaller: a workspace for the float
# sizes serves it too).
set(fixed_targets "")
set(fixed_classes "")
foreach(n ${I2X_MODEL_SIZES})
  if(n EQUAL I2X_MODEL_CARD_N_MAX)
    set(t i2xtraj_rt_fixed)
    set(c I2xTrajRtFixed)
    set(dims "")
  else()
    set(t i2xtraj_rt_fixed_n${n})
    set(c I2xTrajRtFixedN${n})
    set(dims DIMS N_max=${n})
  endif()
  i2x_generate_model(${t}
    ONNX ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/i2xtraj_rt.onnx
    CARD ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/model_card.json
    QUANT ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/quant_params.json
    NAMESPACE i2x::models CLASS ${c} ${dims})
  list(APPEND fixed_targets ${t})
  list(APPEND fixed_classes ${c})
endforeach()
set(I2X_MODEL_FIXED_TARGETS ${fixed_targets} CACHE INTERNAL "")

# i2xtraj_rt_sizes.h: the board's sizes, ascending, for GeneratedModelPredictor<...>.
if(TARGET i2xtraj_rt)
  set(I2X_MODEL_INCLUDES "")
  foreach(t ${targets})
    string(APPEND I2X_MODEL_INCLUDES "#include \"${t}.h\"\n")
  endforeach()
  list(JOIN classes ", " I2X_MODEL_CLASSES)
  list(JOIN I2X_MODEL_SIZES ", " I2X_MODEL_SIZE_LIST)
  configure_file(i2xtraj_rt_sizes.h.in "${CMAKE_CURRENT_BINARY_DIR}/include/i2xtraj_rt_sizes.h")
  add_library(i2xtraj_rt_sizes INTERFACE)
  target_include_directories(i2xtraj_rt_sizes INTERFACE "${CMAKE_CURRENT_BINARY_DIR}/include")
  target_link_libraries(i2xtraj_rt_sizes INTERFACE ${targets})
endif()
# i2xtraj_rt_fixed_sizes.h: the same for the fixed-point model (benchmarks).
if(TARGET i2xtraj_rt_fixed)
  set(I2X_MODEL_FIXED_INCLUDES "")
  foreach(t ${fixed_targets})
    string(APPEND I2X_MODEL_FIXED_INCLUDES "#include \"${t}.h\"\n")
  endforeach()
  list(JOIN fixed_classes ", " I2X_MODEL_FIXED_CLASSES)
  list(JOIN I2X_MODEL_SIZES ", " I2X_MODEL_SIZE_LIST)
  configure_file(i2xtraj_rt_fixed_sizes.h.in
                 "${CMAKE_CURRENT_BINARY_DIR}/include/i2xtraj_rt_fixed_sizes.h")
  add_library(i2xtraj_rt_fixed_sizes INTERFACE)
  target_include_directories(i2xtraj_rt_fixed_sizes INTERFACE "${CMAKE_CURRENT_BINARY_DIR}/include")
  target_link_libraries(i2xtraj_rt_fixed_sizes INTERFACE ${fixed_targets})
endif()

# The layer-by-layer float-vs-fixed report (tests/golden/): both models at the
# card's N_max with --taps (a hook after every kernel call); nothing else links them.
if(I2X_BUILD_TESTS)
  i2x_generate_model(i2xtraj_rt_taps
    ONNX ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/i2xtraj_rt.onnx
    CARD ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/model_card.json
    NAMESPACE i2x::models CLASS I2xTrajRtTaps EXTRA_ARGS --taps)
  i2x_generate_model(i2xtraj_rt_fixed_taps
    ONNX ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/i2xtraj_rt.onnx
    CARD ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/model_card.json
    QUANT ${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj-rt/quant_params.json
    NAMESPACE i2x::models CLASS I2xTrajRtFixedTaps EXTRA_ARGS --taps)
endif()
