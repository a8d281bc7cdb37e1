// The virtual world's rendering and ground truth: the projected box agrees with the segmentation box,
// frames are reproducible from the seed, and GL / model errors are clear.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>

#include "pvm/sim.h"

namespace {

using namespace pvm::sim;

uint64_t hash_frame(const cv::Mat& m, uint64_t h = 0xcbf29ce484222325ull) {
  for (int r = 0; r < m.rows; ++r) {
    const unsigned char* p = m.ptr<unsigned char>(r);
    for (size_t c = 0; c < m.cols * m.elemSize(); ++c) h = (h ^ p[c]) * 0x100000001b3ull;
  }
  return h;
}

uint64_t hash_run(uint64_t seed, CameraMode cam, int frames) {
  SceneOptions o;
  o.seed = seed;
  o.camera = cam;
  o.width = 48;
  o.height = 48;
  o.duration = 10;
  World w(make_scene(o));
  if (cam == CameraMode::kRobot) w.set_autopilot(true);
  Renderer r(w);
  cv::Mat bgr, mask;
  uint64_t h = 0xcbf29ce484222325ull;
  for (int i = 0; i < frames; ++i) {
    w.step_frame();
    FrameTruth t = render_frame(r, w, w.camera(), bgr, &mask);
    h = hash_frame(bgr, h);
    h = hash_frame(mask, h);
    if (t.full) h = (h ^ static_cast<uint64_t>(t.full->x * 7 + t.full->y * 131 + t.full->w * 1031)) * 0x100000001b3ull;
  }
  return h;
}

TEST(SimRender, RendersTheBallAheadOfTheRobot) {
  GlContext gl;
  SceneOptions o;
  o.seed = 3;
  World w(make_scene(o));
  w.place_robot(kApproachStart);
  w.place_target(kApproachStart.x + 0.8, kApproachStart.y);
  Renderer r(w);
  cv::Mat bgr, mask;
  FrameTruth t = render_frame(r, w, w.robot_camera(), bgr, &mask);
  ASSERT_EQ(bgr.cols, 96);
  ASSERT_EQ(bgr.rows, 96);
  ASSERT_EQ(bgr.type(), CV_8UC3);
  ASSERT_TRUE(t.visible.has_value());
  ASSERT_TRUE(t.full.has_value());
  // 0.8 m ahead, a 40 cm ball fills about 2*atan(0.2/0.65)/80° of the width: ~ 36 px at 96.
  EXPECT_GT(t.visible->w, 25);
  EXPECT_LT(t.visible->w, 45);
  // Centred horizontally.
  EXPECT_NEAR(t.visible->x + t.visible->w / 2.0, 48.0, 2.0);
  // The ball's pixels are green.
  const cv::Scalar mean = cv::mean(bgr, mask);
  EXPECT_GT(mean[1], mean[0] + 20);
  EXPECT_GT(mean[1], mean[2] + 20);
  EXPECT_GT(t.visible_pixels, 500);
}

TEST(SimRender, ProjectedBoxAgreesWithSegmentationOnUnoccludedFrames) {
  GlContext gl;
  double iou_sum = 0;
  int n = 0;
  for (uint64_t seed : {11u, 12u}) {
    SceneOptions o;
    o.seed = seed;
    o.camera = CameraMode::kHandheld;
    o.distractors = 0;
    o.occluder = false;
    o.duration = 10;
    World w(make_scene(o));
    Renderer r(w);
    cv::Mat bgr;
    for (int i = 0; i < 60; ++i) {
      w.step_frame();
      FrameTruth t = render_frame(r, w, w.camera(), bgr);
      if (!t.full || !t.visible || t.visible->w < 6 || t.visible->h < 6) continue;
      iou_sum += pvm::box_iou(*t.full, *t.visible);
      ++n;
    }
  }
  ASSERT_GE(n, 30) << "too few frames with the ball in view";
  std::printf("mean IoU(projected, segmentation) = %.4f over %d frames\n", iou_sum / n, n);
  EXPECT_GE(iou_sum / n, 0.95) << "mean IoU over " << n << " frames";
}

TEST(SimRender, BoxesAreClippedAtTheImageEdge) {
  GlContext gl;
  SceneOptions o;
  o.seed = 4;
  o.distractors = 0;
  World w(make_scene(o));
  w.place_robot(kApproachStart);
  // 0.6 m ahead and 38° to the left: the ball is cut by the left edge.
  w.place_target(kApproachStart.x + 0.6 * std::cos(0.66), kApproachStart.y + 0.6 * std::sin(0.66));
  Renderer r(w);
  cv::Mat bgr;
  FrameTruth t = render_frame(r, w, w.robot_camera(), bgr);
  ASSERT_TRUE(t.full && t.visible);
  EXPECT_EQ(t.full->x, 0);
  EXPECT_EQ(t.visible->x, 0);
  EXPECT_GE(pvm::box_iou(*t.full, *t.visible), 0.85);
  // Behind the robot: no box at all.
  w.place_target(kApproachStart.x - 1.0, kApproachStart.y);
  t = render_frame(r, w, w.robot_camera(), bgr);
  EXPECT_FALSE(t.full.has_value());
  EXPECT_FALSE(t.visible.has_value());
}

TEST(SimRender, SameSeedSameFramesOtherSeedOtherFrames) {
  GlContext gl;
  const uint64_t a = hash_run(7, CameraMode::kHandheld, 12);
  const uint64_t b = hash_run(7, CameraMode::kHandheld, 12);
  const uint64_t c = hash_run(8, CameraMode::kHandheld, 12);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  EXPECT_EQ(hash_run(7, CameraMode::kRobot, 12), hash_run(7, CameraMode::kRobot, 12));
  EXPECT_EQ(make_scene({.seed = 5}).mjcf, make_scene({.seed = 5}).mjcf);
  EXPECT_NE(make_scene({.seed = 5}).mjcf, make_scene({.seed = 6}).mjcf);
}

TEST(SimRender, LightsSwitchingOffDarkenTheFrame) {
  GlContext gl;
  SceneOptions o;
  o.seed = 9;
  o.light_events = false;
  Scene sc = make_scene(o);
  // Script every light off from t = 1 s.
  for (int l = 0; l < sc.lights; ++l) sc.events.push_back({1.0, "light_off", l, 5.0});
  World w(sc);
  w.place_robot(kApproachStart);
  Renderer r(w);
  cv::Mat before, after;
  w.step_frame();
  r.render(w, w.robot_camera(), before);
  while (w.time() < 1.2) w.step_frame();
  r.render(w, w.robot_camera(), after);
  EXPECT_LT(cv::mean(after)[1], 0.8 * cv::mean(before)[1]);
}

TEST(SimErrors, RendererWithoutGlContextSaysWhatToDo) {
  ASSERT_FALSE(gl_context_current());
  World w(make_scene({}));
  try {
    Renderer r(w);
    FAIL() << "expected SimError";
  } catch (const pvm::SimError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("no OpenGL context"), std::string::npos) << msg;
    EXPECT_NE(msg.find("GlContext"), std::string::npos) << msg;
  }
}

TEST(SimErrors, BadModelNamesTheElement) {
  try {
    World::from_mjcf("<mujoco><worldbody><geom type=\"sphere\" size=\"0.1\"/><bogus/></worldbody></mujoco>");
    FAIL() << "expected SimError";
  } catch (const pvm::SimError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("does not compile"), std::string::npos) << msg;
    EXPECT_NE(msg.find("bogus"), std::string::npos) << msg;
    EXPECT_NE(msg.find("fix"), std::string::npos) << msg;
  }
  try {
    World::from_mjcf("<mujoco><worldbody><geom name=\"ball\" type=\"sphere\" size=\"0.1\"/></worldbody></mujoco>");
    FAIL() << "expected SimError";
  } catch (const pvm::SimError& e) {
    EXPECT_NE(std::string(e.what()).find("no geom named 'target'"), std::string::npos) << e.what();
  }
  // A well-formed custom model works.
  auto w = World::from_mjcf(
      "<mujoco><worldbody><geom name=\"target\" type=\"sphere\" size=\"0.1\" pos=\"0 0 1\"/></worldbody></mujoco>");
  EXPECT_NEAR(w->target_position()[2], 1.0, 1e-9);
  EXPECT_THROW(make_scene({.width = 4}), pvm::SimError);
}

}  // namespace

namespace {

// No distractor shares the target's colour (an orange box beside the orange box target, a blue
// cylinder beside the blue one), and the scene counts the distractors it placed.
TEST(SimScene, DistractorsNeverWearTheTargetsColour) {
  struct Target {
    pvm::sim::TargetKind kind;
    double r, g, b;
  };
  for (const Target t : {Target{pvm::sim::TargetKind::kBox, 0.95, 0.45, 0.05}, Target{pvm::sim::TargetKind::kCylinder, 0.1, 0.3, 0.9},
                         Target{pvm::sim::TargetKind::kBall, 0.12, 0.62, 0.16}}) {
    for (uint64_t seed = 1; seed <= 40; ++seed) {
      pvm::sim::SceneOptions o;
      o.seed = seed;
      o.target = t.kind;
      const pvm::sim::Scene sc = pvm::sim::make_scene(o);
      int placed = 0;
      for (size_t at = sc.mjcf.find("<geom name=\"distractor"); at != std::string::npos;
           at = sc.mjcf.find("<geom name=\"distractor", at + 1)) {
        ++placed;
        const size_t q = sc.mjcf.find("rgba=\"", at) + 6;
        double r = 0, g = 0, b = 0;
        ASSERT_EQ(std::sscanf(sc.mjcf.c_str() + q, "%lf %lf %lf", &r, &g, &b), 3);
        EXPECT_GT(std::hypot(r - t.r, g - t.g, b - t.b), 0.15) << "seed " << seed << ": " << r << " " << g << " " << b;
      }
      EXPECT_EQ(placed, sc.distractors) << "seed " << seed;
    }
  }
}

}  // namespace

namespace {

// Simulated time keeps to the frame rate at any --fps (whole steps of one count per frame ran 34 ms
// frames at 30 fps, and 2 ms frames at every rate above 500).
TEST(SimWorld, FramesKeepToTheFrameRate) {
  for (const double fps : {20.0, 30.0, 7.0, 300.0, 500.0}) {
    pvm::sim::SceneOptions o;
    o.seed = 3;
    o.fps = fps;
    o.duration = 2.0;
    pvm::sim::World w(pvm::sim::make_scene(o));
    const int frames = static_cast<int>(fps * 1.5);
    for (int k = 0; k < frames; ++k) {
      // Event times map to the frame whose interval holds them (the manifest's frames are the world's).
      ASSERT_EQ(w.frame_of(w.time() + 1e-7), k) << fps << " fps";
      ASSERT_EQ(w.first_frame_from(w.time() - 1e-7), k) << fps << " fps";
      ASSERT_EQ(w.first_frame_from(w.time() + 1e-7), k + 1) << fps << " fps";
      w.step_frame();
      ASSERT_EQ(w.frame_of(w.time() - 1e-7), k) << fps << " fps";
    }
    EXPECT_NEAR(w.time(), frames / fps, 0.0011) << fps << " fps";
  }
}

}  // namespace
