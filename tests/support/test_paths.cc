// The one test object that names the checkout's paths (i2x_test_paths.h).
const char* i2x_test_source_dir() { return I2X_TEST_SOURCE_DIR; }
const char* i2x_test_shared_data() { return I2X_TEST_SHARED_DATA; }
