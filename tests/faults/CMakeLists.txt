# Fault injection on the real binaries: kill -9 at named crash points and at
# random moments, corrupt model versions, a full disk, restarts under clients.
find_package(Torch REQUIRED CONFIG)
# These two drive the binaries' fault points, which only a -DDTFCN_FAULT_POINTS=ON build has.
if(DTFCN_FAULT_POINTS)
  dtfcn_server_test(trainer_faults_test)
  dtfcn_server_test(segmenter_faults_test)
else()
  message(STATUS "trainer_faults_test and segmenter_faults_test need -DDTFCN_FAULT_POINTS=ON; not built")
endif()
dtfcn_server_test(bad_input_test)
target_link_libraries(bad_input_test PRIVATE dtfcn_server_common)
