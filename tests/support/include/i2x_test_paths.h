// Where a test finds the source tree and the shared real recordings.
//
// Every test object is compiled with this header forced in (i2x_test), and
// only tests/support/test_paths.cc names the checkout's absolute paths: so no
// other test's compile line differs between two clones, and ccache serves a
// fresh clone's test objects from an earlier one's build.
#pragma once

const char* i2x_test_source_dir();   // the checkout's root
const char* i2x_test_shared_data();  // ../shared/data/real beside it (I2X_SHARED_DATA)

#define I2X_SOURCE_DIR i2x_test_source_dir()
#define I2X_SHARED_DATA i2x_test_shared_data()
