add_subdirectory(common)
add_subdirectory(segmenter)
add_subdirectory(trainer)
