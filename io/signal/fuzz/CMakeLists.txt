# libFuzzer targets (preset host-fuzz), one per decoder, each with a seed corpus
# in <name>_corpus/; 5 x 20 s keeps CI's fuzz stage under two minutes.
foreach(fuzzer fuzz_can_decode fuzz_dbc_parse fuzz_candump_line fuzz_serial_framer fuzz_tscbm)
  i2x_fuzz_target(${fuzzer} SOURCES ${fuzzer}.cc DEPS i2x_io_signal SECONDS 20)
  if(TARGET ${fuzzer})
    target_compile_definitions(${fuzzer} PRIVATE I2X_SIGNAL_DBC="${I2X_SIGNAL_DBC}")
  endif()
endforeach()
