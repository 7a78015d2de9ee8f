# Integration tests drive the real binaries.
add_test(NAME cli_train_eval_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_train_eval_test.sh $<TARGET_FILE:dtfcn> $<TARGET_FILE:dtfcn-server>
                 $<TARGET_FILE:dtfcn-trainer>)
set_tests_properties(cli_train_eval_test PROPERTIES LABELS integration TIMEOUT 600)
add_test(NAME cli_services_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_services_test.sh $<TARGET_FILE:dtfcn> $<TARGET_FILE:dtfcn-server>
                 $<TARGET_FILE:dtfcn-trainer> $<TARGET_FILE:segment_and_stream>)
set_tests_properties(cli_services_test PROPERTIES LABELS integration TIMEOUT 600)
add_test(NAME cli_any_rig_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_any_rig_test.sh $<TARGET_FILE:dtfcn> $<TARGET_FILE:dtfcn-server>
                 $<TARGET_FILE:dtfcn-trainer> ${DTFCN_TEST_C3D_DIR} ${DTFCN_TEST_GAIT_DIR})
set_tests_properties(cli_any_rig_test PROPERTIES LABELS integration TIMEOUT 600)
# docs/examples/view's pages come from a script; a small run keeps it working.
add_test(NAME view_examples_test
         COMMAND bash -c "SEQUENCES=6 EPOCHS=1 bash $0/docs/examples/view/make_examples.sh $1 $2 && for f in 01_01.bvh.html walk.c3d.html 01_01.png walk.png; do test -s $2/$f || { echo missing $f; exit 1; }; done && grep -q tests/data/mocap/gait/kineticstoolkit/walk.c3d $2/walk.c3d.html"
                 ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR} ${PROJECT_BINARY_DIR}/view_examples)
set_tests_properties(view_examples_test PROPERTIES LABELS integration TIMEOUT 300)
add_test(NAME cli_databases_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_databases_test.sh $<TARGET_FILE:dtfcn> $<TARGET_FILE:dtfcn-server>
                 $<TARGET_FILE:dtfcn-trainer> ${DTFCN_TEST_CMU_DIR} ${DTFCN_TEST_C3D_DIR} ${DTFCN_TEST_GAIT_DIR})
set_tests_properties(cli_databases_test PROPERTIES LABELS integration TIMEOUT 600)

# A capture or ingest machine installs the client alone: no LibTorch in it.
# Library names only: a load address such as 0x...ac1000 holds "c10" too.
add_test(NAME client_links_no_libtorch
         COMMAND bash -c "ldd \"$0\" >/dev/null && ! ldd \"$0\" | awk '{print $1}' | grep -i -e torch -e libc10" $<TARGET_FILE:dtfcn>)
set_tests_properties(client_links_no_libtorch PROPERTIES LABELS integration TIMEOUT 60)

add_library(dtfcn_server_process server_process.cc)
target_compile_options(dtfcn_server_process PRIVATE ${DTFCN_TEST_COMPILE_OPTIONS})
target_include_directories(dtfcn_server_process PUBLIC ${PROJECT_SOURCE_DIR})

find_package(Torch REQUIRED CONFIG)
# gtest programs that spawn dtfcn-server.
function(dtfcn_server_test name)
  add_executable(${name} ${name}.cc)
  target_compile_options(${name} PRIVATE ${DTFCN_TEST_COMPILE_OPTIONS})
  target_link_libraries(${name} PRIVATE dtfcn_package dtfcn_io dtfcn_test_models dtfcn_proto_grpc
                                        dtfcn_server_process ${TORCH_LIBRARIES} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE DTFCN_TEST_BVH_DIR="${DTFCN_TEST_BVH_DIR}"
                                             DTFCN_TEST_C3D_DIR="${DTFCN_TEST_C3D_DIR}"
                                             DTFCN_TEST_GAIT_DIR="${DTFCN_TEST_GAIT_DIR}"
                                             DTFCN_TEST_CMU_DIR="${DTFCN_TEST_CMU_DIR}"
                                             DTFCN_SERVER_BINARY="$<TARGET_FILE:dtfcn-server>"
                                             DTFCN_TRAINER_BINARY="$<TARGET_FILE:dtfcn-trainer>"
                                             DTFCN_CLI_BINARY="$<TARGET_FILE:dtfcn>"
                                             DTFCN_PROJECT_VERSION="${PROJECT_VERSION}")
  add_dependencies(${name} dtfcn-server dtfcn-trainer dtfcn)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS integration TIMEOUT 600)
endfunction()

dtfcn_server_test(segmenter_server_test)
dtfcn_server_test(segmenter_lifecycle_test)
dtfcn_server_test(trainer_server_test)
dtfcn_server_test(prometheus_scrape_test)
target_compile_definitions(prometheus_scrape_test PRIVATE PROMETHEUS_BINARY="/usr/bin/prometheus"
                                                          DTFCN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The monitoring files: promtool validates the config and rules and runs the alerts' unit tests.
add_test(NAME promtool_test
         COMMAND bash -c "promtool check config prometheus.yml && promtool check rules alerts.yml && promtool test rules alerts_test.yml"
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}/deploy/prometheus)
set_tests_properties(promtool_test PROPERTIES LABELS integration TIMEOUT 120)

# deploy/: manifests, compose, dashboard and Dockerfile agree with the binaries.
add_test(NAME deploy_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/deploy_test.py ${PROJECT_SOURCE_DIR}
                 $<TARGET_FILE:dtfcn-server> $<TARGET_FILE:dtfcn-trainer>)
set_tests_properties(deploy_test PROPERTIES LABELS integration TIMEOUT 120)

# The Python client package, pip-installed into a venv, and its pytest suite.
add_test(NAME python_client_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/python_client_test.sh $<TARGET_FILE:dtfcn> $<TARGET_FILE:dtfcn-server>
                 ${PROJECT_SOURCE_DIR} $<TARGET_FILE:dtfcn-trainer>)
set_tests_properties(python_client_test PROPERTIES LABELS integration TIMEOUT 300)

# dtfcn view's pages in headless Chromium (chromedriver, python3-selenium);
# the screenshots stay in the build tree.
add_test(NAME view_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/view_test.sh $<TARGET_FILE:dtfcn> $<TARGET_FILE:dtfcn-server>
                 $<TARGET_FILE:dtfcn-trainer> ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/view_screenshots)
set_tests_properties(view_test PROPERTIES LABELS integration TIMEOUT 300)

# The README's main job, on this build tree (serial: it re-runs cmake on it).
# A test that dies takes its services with it (server_process.cc). Serial: it
# runs segmenter_server_test, whose folder another run of it would share.
add_test(NAME orphan_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/orphan_test.sh $<TARGET_FILE:segmenter_server_test>)
set_tests_properties(orphan_test PROPERTIES LABELS integration TIMEOUT 120 RUN_SERIAL TRUE)
add_test(NAME quickstart_test
         COMMAND bash -c "out=$(EPOCHS=1 BUILD_DIR='${CMAKE_BINARY_DIR}' WORK_DIR=\"$0\" bash '${PROJECT_SOURCE_DIR}/deploy/quickstart.sh' 2>&1) || { echo \"$out\"; exit 1; }; echo \"$out\" | tail -12; echo \"$out\" | grep -q '01_01.bvh: 2752 frames at 120 Hz, model walker version 1' && echo \"$out\" | grep -q 'Metrics:'"
                 ${CMAKE_CURRENT_BINARY_DIR}/quickstart_work)
set_tests_properties(quickstart_test PROPERTIES LABELS integration TIMEOUT 900 RUN_SERIAL TRUE)
