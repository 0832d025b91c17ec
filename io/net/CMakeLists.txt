# The one UDP socket of io (payload fragments out; track feed and TSCBM in), and
# the RSU 4.1 immediate-forward hand-off of fragments to a roadside radio.
i2x_library(i2x_io_net SOURCES src/udp_socket.cc src/immediate_forward.cc src/kernel_drops.cc)
i2x_test(udp_socket_test SOURCES src/udp_socket_test.cc DEPS i2x_io_net i2x_udp_receive
         LABELS unit)
i2x_test(immediate_forward_test SOURCES src/immediate_forward_test.cc DEPS i2x_io_net
         LABELS unit)
