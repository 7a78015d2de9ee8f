# One test executable per test file (LevelDB habit); each links only the
# libraries it tests.
set(DTFCN_TEST_BVH_DIR "/usr/share/assimp/models/BVH" CACHE PATH
    "Folder with the CMU BVH files of Debian's assimp-testmodels")

function(dtfcn_unit_test name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE DTFCN_TEST_BVH_DIR="${DTFCN_TEST_BVH_DIR}")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS unit TIMEOUT 300)
endfunction()

dtfcn_unit_test(sha256_test dtfcn_util)
dtfcn_unit_test(file_util_test dtfcn_util)
dtfcn_unit_test(bvh_reader_test dtfcn_io)
dtfcn_unit_test(bvh_malformed_test dtfcn_io)
dtfcn_unit_test(bvh_writer_test dtfcn_io)
dtfcn_unit_test(kinematics_test dtfcn_io)
dtfcn_unit_test(labels_test dtfcn_io)
dtfcn_unit_test(dataset_test dtfcn_io)
dtfcn_unit_test(synth_test dtfcn_io)
dtfcn_unit_test(encode_test dtfcn_encode)
dtfcn_unit_test(metrics_test dtfcn_eval)

# Tests that use LibTorch directly.
find_package(Torch REQUIRED CONFIG)
dtfcn_unit_test(networks_test dtfcn_nets ${TORCH_LIBRARIES})
dtfcn_unit_test(package_test dtfcn_package dtfcn_io ${TORCH_LIBRARIES})
dtfcn_unit_test(train_test dtfcn_train ${TORCH_LIBRARIES})
foreach(t networks_test package_test)
  target_precompile_headers(${t} PRIVATE <torch/torch.h>)
endforeach()
dtfcn_unit_test(stream_engine_test dtfcn_stream dtfcn_io ${TORCH_LIBRARIES})
target_precompile_headers(stream_engine_test PRIVATE <torch/torch.h>)
dtfcn_unit_test(repository_test dtfcn_repository dtfcn_io ${TORCH_LIBRARIES})
target_precompile_headers(repository_test PRIVATE <torch/torch.h>)
