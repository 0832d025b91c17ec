# Python tests of the scene-data package, run by Debian's Python through pytest.
# One ctest entry per test file; fast files are `unit`, long runs `slow`.
set_property(DIRECTORY APPEND PROPERTY LABELS sim)

function(i2x_py_test file label)
  get_filename_component(stem "${file}" NAME_WE)
  add_test(NAME sim_${stem}
           COMMAND ${I2X_PYTHON} -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/tests/${file}"
           WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}")
  set_tests_properties(sim_${stem} PROPERTIES LABELS ${label} TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_SOURCE_DIR};I2X_SHARED_DATA=${I2X_SHARED_DATA};SUMO_HOME=/usr/share/sumo;PYTHONDONTWRITEBYTECODE=1")
endfunction()

# Python does not depend on the target: cross builds would only run the same
# host tests again.
if(I2X_BUILD_TESTS AND NOT CMAKE_CROSSCOMPILING)
  foreach(file test_dbc.py test_signals.py test_sample.py test_loaders.py test_generate.py test_observe.py test_real.py)
    i2x_py_test(${file} unit)
  endforeach()
  i2x_py_test(test_build_dataset.py slow)
endif()
