# The one UDP socket of io (payload fragments out; track feed and TSCBM in).
i2x_library(i2x_io_net SOURCES src/udp_socket.cc)
i2x_test(udp_socket_test SOURCES src/udp_socket_test.cc DEPS i2x_io_net i2x_udp_receive
         LABELS unit)
