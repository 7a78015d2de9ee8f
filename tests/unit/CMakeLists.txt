# One test executable per test file (LevelDB habit); each links only the
# libraries it tests.
set(DTFCN_TEST_BVH_DIR "/usr/share/assimp/models/BVH" CACHE PATH
    "Folder with the CMU BVH files of Debian's assimp-testmodels")

# Real recordings live in the repository (tests/data/mocap, each folder with
# its SOURCE.md and license): a fresh clone's tests need nothing beside it.
set(DTFCN_TEST_C3D_DIR "${PROJECT_SOURCE_DIR}/tests/data/mocap/c3d" CACHE PATH
    "Folder with the real C3D files (Qualisys.c3d, Vicon.c3d, Optotrak.c3d)")
set(DTFCN_TEST_GAIT_DIR "${PROJECT_SOURCE_DIR}/tests/data/mocap/gait" CACHE PATH
    "Folder with the real gait trials and their EVENTS.csv")
set(DTFCN_TEST_CMU_DIR "${PROJECT_SOURCE_DIR}/tests/data/mocap/cmu" CACHE PATH
    "Folder with CMU takes as ASF/AMC (amc/) and in the Daz BVH rig (daz/)")

function(dtfcn_unit_test name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_compile_options(${name} PRIVATE ${DTFCN_TEST_COMPILE_OPTIONS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE DTFCN_TEST_BVH_DIR="${DTFCN_TEST_BVH_DIR}"
                                             DTFCN_TEST_C3D_DIR="${DTFCN_TEST_C3D_DIR}"
                                             DTFCN_TEST_GAIT_DIR="${DTFCN_TEST_GAIT_DIR}"
                                             DTFCN_TEST_CMU_DIR="${DTFCN_TEST_CMU_DIR}")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS unit TIMEOUT 300)
endfunction()

dtfcn_unit_test(sha256_test dtfcn_util)
dtfcn_unit_test(file_util_test dtfcn_util)
dtfcn_unit_test(session_slots_test dtfcn_session_slots)
dtfcn_unit_test(capture_input_test dtfcn_stream_input)
dtfcn_unit_test(work_pool_test dtfcn_server_common)
dtfcn_unit_test(job_store_test dtfcn_job_store)
dtfcn_unit_test(bvh_reader_test dtfcn_io)
dtfcn_unit_test(bvh_malformed_test dtfcn_io)
dtfcn_unit_test(bvh_writer_test dtfcn_io)
dtfcn_unit_test(asf_amc_test dtfcn_encode)
dtfcn_unit_test(c3d_test dtfcn_io)
dtfcn_unit_test(kinematics_test dtfcn_io)
dtfcn_unit_test(labels_test dtfcn_io)
dtfcn_unit_test(dataset_test dtfcn_synth)
dtfcn_unit_test(synth_test dtfcn_synth)
dtfcn_unit_test(encode_test dtfcn_encode dtfcn_synth)
dtfcn_unit_test(body_test dtfcn_encode dtfcn_synth)
dtfcn_unit_test(auto_map_test dtfcn_encode)
dtfcn_unit_test(gait_score_test dtfcn_eval dtfcn_encode dtfcn_synth)
dtfcn_unit_test(hybrid_strikes_test dtfcn_eval)
dtfcn_unit_test(metrics_test dtfcn_eval)
dtfcn_unit_test(calibration_test dtfcn_eval)
dtfcn_unit_test(novelty_test dtfcn_eval)
dtfcn_unit_test(proto_json_test dtfcn_cli_commands)
dtfcn_unit_test(capture_take_test dtfcn_cli_commands)

# Tests that use LibTorch directly.
find_package(Torch REQUIRED CONFIG)
add_library(dtfcn_test_models test_models.cc)
target_include_directories(dtfcn_test_models PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dtfcn_test_models PUBLIC dtfcn_package dtfcn_io PRIVATE ${TORCH_LIBRARIES})
target_compile_definitions(dtfcn_test_models PRIVATE DTFCN_TEST_BVH_DIR="${DTFCN_TEST_BVH_DIR}")
dtfcn_unit_test(networks_test dtfcn_nets ${TORCH_LIBRARIES})
dtfcn_unit_test(package_test dtfcn_package dtfcn_io dtfcn_test_models ${TORCH_LIBRARIES})
dtfcn_unit_test(train_test dtfcn_evaluation dtfcn_synth ${TORCH_LIBRARIES})
dtfcn_unit_test(fine_tune_test dtfcn_evaluation dtfcn_synth ${TORCH_LIBRARIES})
dtfcn_unit_test(augment_test dtfcn_train ${TORCH_LIBRARIES})
dtfcn_torch_pch(fine_tune_test)
dtfcn_torch_pch(dtfcn_test_models)
dtfcn_torch_pch(networks_test)
dtfcn_torch_pch(package_test)
dtfcn_unit_test(stream_engine_test dtfcn_stream dtfcn_io dtfcn_test_models ${TORCH_LIBRARIES})
dtfcn_torch_pch(stream_engine_test)
dtfcn_unit_test(repository_test dtfcn_repository dtfcn_io dtfcn_test_models ${TORCH_LIBRARIES})
dtfcn_torch_pch(repository_test)
dtfcn_unit_test(stream_scheduler_test dtfcn_segmenter dtfcn_test_models ${TORCH_LIBRARIES})
dtfcn_unit_test(stream_admission_test dtfcn_stream_admission)

# The trainer's dataset summaries (server/trainer/dataset_catalog.h).
dtfcn_unit_test(dataset_catalog_test dtfcn_trainer dtfcn_synth)
