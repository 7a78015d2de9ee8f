# The synthetic labelled-motion generator behind `dtfcn synth` (tests, the study).
add_library(dtfcn_synth synth.cc)
target_link_libraries(dtfcn_synth PUBLIC dtfcn_io)
