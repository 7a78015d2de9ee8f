# Integration tests drive the real binaries.
add_test(NAME cli_train_eval_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_train_eval_test.sh $<TARGET_FILE:dtfcn>)
set_tests_properties(cli_train_eval_test PROPERTIES LABELS integration TIMEOUT 600)
