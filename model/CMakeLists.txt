# Python tests of the reference model, run by Debian's Python through pytest.
# One ctest entry per test file, beside the code it tests; fast files are `unit`,
# long runs `slow`. They exercise no C++, so the sanitizer and cross builds skip
# them instead of running the same Python three times.
set_property(DIRECTORY APPEND PROPERTY LABELS model)

function(i2x_model_py_test file label)
  get_filename_component(stem "${file}" NAME_WE)
  add_test(NAME model_${stem}
           COMMAND ${I2X_PYTHON} -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj/${file}"
           WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}")
  set_tests_properties(model_${stem} PROPERTIES LABELS "${label};model" TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_SOURCE_DIR};I2X_SHARED_DATA=${I2X_SHARED_DATA};OMP_NUM_THREADS=1;OPENBLAS_NUM_THREADS=1;PYTHONDONTWRITEBYTECODE=1")
endfunction()

if(I2X_BUILD_TESTS AND NOT CMAKE_CROSSCOMPILING AND NOT CMAKE_CXX_FLAGS MATCHES "sanitize")
  foreach(file metrics_test.py preprocess_test.py baselines_test.py model_test.py export_test.py train_test.py
               golden_test.py cli_test.py)
    i2x_model_py_test(${file} unit)
  endforeach()
endif()
