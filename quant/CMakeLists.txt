# Post-training calibration (Python). The fast tests check the committed parameter file and the
# calibration's building blocks; the full re-calibration (about 20 min) is `slow`.
i2x_py_test(quant_calibration FILE "${CMAKE_CURRENT_SOURCE_DIR}/quant_test.py" LABELS unit)
i2x_py_test(quant_full_calibration FILE "${CMAKE_CURRENT_SOURCE_DIR}/calibrate_slow_test.py" LABELS slow)
# The QDQ ONNX export of the committed quantization (ONNX Runtime's int8 peer, bench/peers.py).
i2x_py_test(quant_qdq_export FILE "${CMAKE_CURRENT_SOURCE_DIR}/qdq_export_test.py" LABELS unit)
