# Fault injection on the real binaries: kill -9 at named crash points and at
# random moments, corrupt model versions, a full disk, restarts under clients.
find_package(Torch REQUIRED CONFIG)
dtfcn_server_test(trainer_faults_test)
dtfcn_server_test(segmenter_faults_test)
dtfcn_server_test(bad_input_test)
target_link_libraries(bad_input_test PRIVATE dtfcn_server_common)
