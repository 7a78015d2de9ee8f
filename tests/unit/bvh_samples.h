// A small valid BVH file the reader tests start from: a root with position
// and rotation channels, one child joint with an end site, two frames.
#ifndef DTFCN_TESTS_UNIT_BVH_SAMPLES_H_
#define DTFCN_TESTS_UNIT_BVH_SAMPLES_H_

namespace dtfcn {

inline constexpr char kTwoJointBvh[] = R"(HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 2 3 0 0 0 0 0 0
4 5 6 0 0 0 0 0 0
)";

}  // namespace dtfcn

#endif  // DTFCN_TESTS_UNIT_BVH_SAMPLES_H_
