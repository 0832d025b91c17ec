i2x_library(i2x_runtime SOURCES src/cv_predictor.cc)

i2x_test(cv_predictor_test SOURCES src/cv_predictor_test.cc DEPS i2x_runtime LABELS unit)

# Float and fixed-point kernels the generated models call.
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/kernels/CMakeLists.txt")
  add_subdirectory(kernels)
endif()
