// The virtual world (src/sim): a seeded MuJoCo room with a target object, distractors, changing
// lights, a differential-drive robot with a forward camera and a hand-held camera; headless rendering
// (OSMesa) and per-frame ground truth. See docs/virtual-world.md.
#pragma once
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pvm/box.h"
#include "pvm/errors.h"

struct mjModel_;
struct mjData_;

namespace pvm {

// The virtual world cannot be built or rendered: a MuJoCo model that does not compile, no OpenGL
// context, an impossible render size. The message names the cause and the fix.
class SimError : public Error {
 public:
  using Error::Error;
};

namespace sim {

enum class TargetKind { kBall, kBox, kCylinder };
enum class CameraMode { kRobot, kHandheld };

// "ball", "box", "cylinder" / "robot", "handheld". Throw UsageError naming `option` and the choices.
TargetKind parse_target(const std::string& s, const std::string& option = "--object");
CameraMode parse_camera(const std::string& s, const std::string& option = "--camera");
std::string to_string(TargetKind t);
std::string to_string(CameraMode c);

// What a scene is made of. Everything not fixed here is drawn from `seed`.
struct SceneOptions {
  uint64_t seed = 1;
  TargetKind target = TargetKind::kBall;
  CameraMode camera = CameraMode::kRobot;  // the camera the script aims (occluder, hand-held path)
  int width = 96, height = 96;             // render size: the offscreen buffer is made this size
  double fps = 20;                         // frames per simulated second (physics runs at 500 Hz)
  double duration = 60;                    // seconds of scripted events to generate
  int distractors = -1;                    // distractor objects; -1 = 3..6 drawn from the seed
  bool light_events = true;                // lights move, dim and switch on a seeded schedule
  bool target_pushes = true;               // the target is pushed now and then (it rolls)
  bool occluder = true;                    // a panel that slides between the hand-held camera and the target
  bool shadows = true;                     // ceiling spot lights cast shadows (the main rendering cost)
  // Keep distractors out of the robot's approach field (Experiment 3 trials).
  bool clear_approach_field = false;
};

// One event of a scene's script, for the manifest: a light switching, dimming or moving, a push, an
// occluder pass, the hand-held camera looking away.
struct SceneEvent {
  double t = 0;      // simulated seconds from the start
  std::string kind;  // "light_off", "light_on", "light_dim", "light_move", "push", "occluder", "look_away"
  int light = -1;    // light index for light events
  double duration = 0;
  double p1 = 0, p2 = 0;  // kind-specific: push angle/speed, move offset x/y, dim factor, look-away angle
};

// A generated scene: the MJCF text and the script of its events. Pure function of the options.
struct Scene {
  SceneOptions options;
  std::string mjcf;
  std::vector<SceneEvent> events;
  double target_radius = 0.2;  // ball radius; half extent for box/cylinder
  std::string target_color;    // "green" for the ball
  int distractors = 0;
  int lights = 0;                // lights in the model: 0 = the sun, then the ceiling spots
  std::vector<double> cam_path;  // hand-held path: amplitudes, frequencies and phases (see world.cpp)
};
Scene make_scene(const SceneOptions& opt);

// Pose of a body on the floor plane.
struct Pose2 {
  double x = 0, y = 0, yaw = 0;  // metres, radians (yaw 0 = +x)
};
// Experiment 3's fixed start of the robot (facing +x); scenes keep this spot free.
inline constexpr Pose2 kApproachStart{-1.2, 0.0, 0.0};

// The simulated world: a compiled model and its state, advanced one video frame at a time. Owns the
// MuJoCo model and data.
class World {
 public:
  // Compiles scene.mjcf. Throws SimError with MuJoCo's message (line, element) and the fix.
  explicit World(const Scene& scene);
  // Compiles any MJCF text (for new scenes and tests). Throws SimError like the above.
  static std::unique_ptr<World> from_mjcf(const std::string& mjcf, const SceneOptions& opt = {});
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  // Advances 1/fps simulated seconds, running the scene's script (lights, pushes, occluder, the
  // hand-held camera's path) and the wheel commands.
  void step_frame();
  double time() const;
  int frame() const { return frame_; }
  // The frame whose simulated interval holds time t (step_frame: frame k starts at the physics step
  // nearest k / fps): the frame a push at t acts in.
  int frame_of(double t) const;
  // The first frame that starts at or after t: the first that shows a light, occluder or look-away
  // event beginning at t (they are tested at each frame's start).
  int first_frame_from(double t) const;

  // Wheel angular speeds in rad/s (positive = forward); clamped to the motors' range.
  void set_wheel_speeds(double left, double right);
  // Scripted robot wandering (synth with the robot camera) instead of set_wheel_speeds.
  void set_autopilot(bool on) { autopilot_ = on; }
  void place_robot(const Pose2& p);
  void place_target(double x, double y);
  Pose2 robot_pose() const;
  cv::Vec3d target_position() const;
  // True when a robot geom touches the target geom in the current state.
  bool robot_touches_target() const;
  // True when the robot touched the target at any physics step of the last step_frame().
  bool bumped() const { return bumped_; }

  // Camera ids: the robot's forward camera and the hand-held camera.
  int robot_camera() const { return robot_cam_; }
  int handheld_camera() const { return hand_cam_; }
  // The camera of the scene's camera mode.
  int camera() const { return scene_.options.camera == CameraMode::kRobot ? robot_cam_ : hand_cam_; }
  int target_geom() const { return target_geom_; }
  const Scene& scene() const { return scene_; }
  const mjModel_* model() const { return m_; }
  mjData_* data() const { return d_; }
  static constexpr double kWheelRadius = 0.05;
  static constexpr double kWheelBase = 0.26;  // distance between the wheels
  static constexpr double kMaxWheelSpeed = 12.0;

 private:
  World(const std::string& mjcf, const Scene& scene);
  void apply_script();
  void autopilot();
  void move_handheld();

  Scene scene_;
  mjModel_* m_ = nullptr;
  mjData_* d_ = nullptr;
  int frame_ = 0;
  int robot_cam_ = -1, hand_cam_ = -1, target_geom_ = -1, target_body_ = -1;
  int robot_body_ = -1, hand_mocap_ = -1, occluder_mocap_ = -1;
  int act_left_ = -1, act_right_ = -1, robot_qpos_ = -1, robot_qvel_ = -1, target_qpos_ = -1, target_qvel_ = -1;
  std::vector<double> light_base_diffuse_, light_base_pos_;
  bool autopilot_ = false, bumped_ = false;
  double way_x_ = 0, way_y_ = 0, way_until_ = -1;
  uint64_t script_seed_ = 0;
};

// A headless OpenGL context (OSMesa, on the CPU), current on the calling thread while it lives.
// Throws SimError when OSMesa cannot create it.
class GlContext {
 public:
  GlContext();
  ~GlContext();
  GlContext(const GlContext&) = delete;
  GlContext& operator=(const GlContext&) = delete;
  void make_current();

 private:
  void* ctx_ = nullptr;
  std::vector<unsigned char> buf_;
};

// True when an OpenGL context is current on this thread.
bool gl_context_current();

// Renders a world's cameras offscreen at the scene's size. Requires a current GL context (a live
// GlContext on this thread); throws SimError naming the cause and the fix otherwise.
class Renderer {
 public:
  explicit Renderer(const World& world);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;
  int width() const { return w_; }
  int height() const { return h_; }
  // BGR uint8 image of `camera`, top row first.
  void render(const World& world, int camera, cv::Mat& bgr);
  // Per-pixel mask (CV_8U, 255) of the target geom as seen by `camera`, from MuJoCo's segmentation
  // rendering; also returns the number of target pixels.
  int render_target_mask(const World& world, int camera, cv::Mat& mask);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int w_ = 0, h_ = 0;
};

// Ground truth of one frame.
struct FrameTruth {
  MaybeBox full;     // the target's whole box projected by the camera model, clipped at the edges
  MaybeBox visible;  // the box of its visible pixels (segmentation); absent when fully hidden
  int visible_pixels = 0;
  double distance = 0;  // camera to target centre, metres
};

// The target's projected box for `camera` at image size w×h: exact for the ball (tangent planes) and
// the box (corners), 64-point rims for the cylinder; absent when it is behind the camera or entirely
// outside the image. A pixel column/row is in the box when its centre is.
MaybeBox projected_target_box(const World& world, int camera, int w, int h);
// Bounding box of the non-zero pixels of a mask with at least `min_pixels` of them, else absent.
MaybeBox mask_box(const cv::Mat& mask, int min_pixels = 1);

// Renders the frame and its ground truth in one call.
FrameTruth render_frame(Renderer& r, const World& world, int camera, cv::Mat& bgr, cv::Mat* mask = nullptr);

}  // namespace sim
}  // namespace pvm
