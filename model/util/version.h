// The product's version, as dtfcn_build_info and model cards report it:
// project(VERSION) of the top CMakeLists.txt, followed by `git describe`
// when the build was configured in a checkout ("0.1.0+g3bfd618-dirty").
#ifndef DTFCN_MODEL_UTIL_VERSION_H_
#define DTFCN_MODEL_UTIL_VERSION_H_

namespace dtfcn {

const char* ProductVersion();

}  // namespace dtfcn

#endif  // DTFCN_MODEL_UTIL_VERSION_H_
