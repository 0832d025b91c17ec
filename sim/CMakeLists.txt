# Python tests of the scene-data package; fast files are `unit`, long runs `slow`.
foreach(file test_dbc.py test_signals.py test_sample.py test_loaders.py test_generate.py
             test_observe.py test_real.py test_slip_and_bikes.py)
  get_filename_component(stem "${file}" NAME_WE)
  i2x_py_test(sim_${stem} FILE "${CMAKE_CURRENT_SOURCE_DIR}/tests/${file}" LABELS unit
              ENVIRONMENT SUMO_HOME=/usr/share/sumo)
endforeach()
i2x_py_test(sim_test_build_dataset FILE "${CMAKE_CURRENT_SOURCE_DIR}/tests/test_build_dataset.py"
            LABELS slow ENVIRONMENT SUMO_HOME=/usr/share/sumo)
