# The generated models behind a pipe for `python3 -m i2xtraj evaluate --cpp`
# (issue 19 item 5): the float and fixed-point classes at every size the board
# profile generates, fed the card's inputs by model/i2xtraj/cpp_models.py.
add_executable(i2xtraj_eval_runner i2xtraj_eval_runner.cc)
target_link_libraries(i2xtraj_eval_runner PRIVATE i2xtraj_rt_sizes i2xtraj_rt_fixed_sizes)
i2x_warnings(i2xtraj_eval_runner)

# The C++ path on a few windows against PyTorch (model/i2xtraj/cpp_models_test.py):
# registered as i2x_py_test does, but run from model/ (it imports i2xtraj).
if(NOT CMAKE_CROSSCOMPILING AND NOT CMAKE_CXX_FLAGS MATCHES "sanitize")
  set(model_dir "${CMAKE_SOURCE_DIR}/model")
  add_test(NAME model_cpp_models_test
           COMMAND ${I2X_PYTHON} -m pytest -q -p no:cacheprovider "${model_dir}/i2xtraj/cpp_models_test.py"
           WORKING_DIRECTORY "${model_dir}")
  set_tests_properties(model_cpp_models_test PROPERTIES LABELS "unit;model" TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${model_dir};I2X_SOURCE_DIR=${CMAKE_SOURCE_DIR};OMP_NUM_THREADS=1;OPENBLAS_NUM_THREADS=1;PYTHONDONTWRITEBYTECODE=1;I2X_EVAL_RUNNER=$<TARGET_FILE:i2xtraj_eval_runner>")
endif()
