# Python tests of the reference model, beside the code they test; fast files
# are `unit`, long runs `slow`.
foreach(file metrics_test.py preprocess_test.py baselines_test.py model_test.py export_test.py
             train_test.py golden_test.py cli_test.py realdata_test.py physics_test.py
             demo_physics_test.py augment_test.py)
  get_filename_component(stem "${file}" NAME_WE)
  i2x_py_test(model_${stem} FILE "${CMAKE_CURRENT_SOURCE_DIR}/i2xtraj/${file}" LABELS unit)
endforeach()
