// The simulated world: compiles a scene's MJCF with MuJoCo and advances it one video frame at a time,
// playing the scene's script (lights, pushes, occluder, hand-held camera) and the robot's wheels.
#include <fmt/format.h>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "pvm/sim.h"
#include "sim/mujoco_errors.h"
#include "sim/rng.h"

namespace pvm::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;

double smooth_window(double t, double t0, double dur, double ramp) {
  if (t < t0 || t >= t0 + dur) return 0.0;
  const double r = std::min(ramp, dur / 2);
  return std::clamp(std::min(t - t0, t0 + dur - t) / r, 0.0, 1.0);
}

int id_of(const mjModel* m, mjtObj type, const char* name) { return mj_name2id(m, type, name); }

}  // namespace

World::World(const Scene& scene) : World(scene.mjcf, scene) {}

std::unique_ptr<World> World::from_mjcf(const std::string& mjcf, const SceneOptions& opt) {
  Scene sc;
  sc.options = opt;
  sc.mjcf = mjcf;
  return std::unique_ptr<World>(new World(mjcf, sc));
}

World::World(const std::string& mjcf, const Scene& scene) : scene_(scene) {
  install_mujoco_handlers();
  mjVFS vfs;
  mj_defaultVFS(&vfs);
  const char* fname = "pvm_scene.xml";
  if (mj_makeEmptyFileVFS(&vfs, fname, static_cast<int>(mjcf.size())) != 0) {
    throw SimError("cannot hold the scene's MJCF in MuJoCo's virtual file system — the text is too large");
  }
  const int fi = mj_findFileVFS(&vfs, fname);
  std::memcpy(vfs.filedata[fi], mjcf.data(), mjcf.size());
  char err[1024] = {0};
  m_ = mj_loadXML(fname, &vfs, err, sizeof err);
  mj_deleteVFS(&vfs);
  if (!m_) {
    std::string msg = err;
    for (char& c : msg)
      if (c == '\n') c = ' ';
    throw SimError(
        fmt::format("the MuJoCo model does not compile: {} — fix that element of the MJCF text "
                    "(docs/virtual-world.md, \"New objects and scenes\")",
                    msg));
  }
  d_ = mj_makeData(m_);
  target_geom_ = id_of(m_, mjOBJ_GEOM, "target");
  if (target_geom_ < 0) {
    mj_deleteData(d_);
    mj_deleteModel(m_);
    throw SimError(
        "the MuJoCo model has no geom named 'target' — name the object to track 'target' "
        "(docs/virtual-world.md, \"New objects and scenes\")");
  }
  target_body_ = m_->geom_bodyid[target_geom_];
  robot_cam_ = id_of(m_, mjOBJ_CAMERA, "robot_cam");
  hand_cam_ = id_of(m_, mjOBJ_CAMERA, "hand_cam");
  robot_body_ = id_of(m_, mjOBJ_BODY, "robot");
  if (int b = id_of(m_, mjOBJ_BODY, "hand"); b >= 0) hand_mocap_ = m_->body_mocapid[b];
  if (int b = id_of(m_, mjOBJ_BODY, "occluder"); b >= 0) occluder_mocap_ = m_->body_mocapid[b];
  act_left_ = id_of(m_, mjOBJ_ACTUATOR, "left");
  act_right_ = id_of(m_, mjOBJ_ACTUATOR, "right");
  if (int j = id_of(m_, mjOBJ_JOINT, "robot_joint"); j >= 0) {
    robot_qpos_ = m_->jnt_qposadr[j];
    robot_qvel_ = m_->jnt_dofadr[j];
  }
  if (int j = id_of(m_, mjOBJ_JOINT, "target_joint"); j >= 0) {
    target_qpos_ = m_->jnt_qposadr[j];
    target_qvel_ = m_->jnt_dofadr[j];
  }
  light_base_diffuse_.assign(m_->light_diffuse, m_->light_diffuse + 3 * m_->nlight);
  light_base_pos_.assign(m_->light_pos, m_->light_pos + 3 * m_->nlight);
  script_seed_ = scene.options.seed;
  mj_forward(m_, d_);
}

World::~World() {
  if (d_) mj_deleteData(d_);
  if (m_) mj_deleteModel(m_);
}

double World::time() const { return d_->time; }

void World::set_wheel_speeds(double left, double right) {
  if (act_left_ < 0 || act_right_ < 0) {
    throw SimError("this model has no wheel actuators 'left' and 'right' — add the robot of make_scene() to it");
  }
  d_->ctrl[act_left_] = std::clamp(left, -kMaxWheelSpeed, kMaxWheelSpeed);
  d_->ctrl[act_right_] = std::clamp(right, -kMaxWheelSpeed, kMaxWheelSpeed);
}

void World::place_robot(const Pose2& p) {
  if (robot_qpos_ < 0)
    throw SimError("this model has no free joint 'robot_joint' — add the robot of make_scene() to it");
  double* q = d_->qpos + robot_qpos_;
  q[0] = p.x;
  q[1] = p.y;
  q[2] = 0.0;
  q[3] = std::cos(p.yaw / 2);
  q[4] = 0;
  q[5] = 0;
  q[6] = std::sin(p.yaw / 2);
  for (int i = 0; i < 6; ++i) d_->qvel[robot_qvel_ + i] = 0;
  mj_forward(m_, d_);
}

void World::place_target(double x, double y) {
  if (target_qpos_ < 0)
    throw SimError("this model's target has no free joint 'target_joint' — give it one to place it");
  double* q = d_->qpos + target_qpos_;
  q[0] = x;
  q[1] = y;
  q[2] = scene_.options.target == TargetKind::kBall ? scene_.target_radius + 0.001 : 0.151;
  q[3] = 1;
  q[4] = q[5] = q[6] = 0;
  for (int i = 0; i < 6; ++i) d_->qvel[target_qvel_ + i] = 0;
  mj_forward(m_, d_);
}

Pose2 World::robot_pose() const {
  if (robot_body_ < 0) return {};
  const double* p = d_->xpos + 3 * robot_body_;
  const double* q = d_->xquat + 4 * robot_body_;
  const double yaw = std::atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] * q[2] + q[3] * q[3]));
  return {p[0], p[1], yaw};
}

cv::Vec3d World::target_position() const {
  const double* p = d_->geom_xpos + 3 * target_geom_;
  return {p[0], p[1], p[2]};
}

bool World::robot_touches_target() const {
  if (robot_body_ < 0) return false;
  for (int i = 0; i < d_->ncon; ++i) {
    const mjContact& c = d_->contact[i];
    int other = -1;
    if (c.geom1 == target_geom_) other = c.geom2;
    if (c.geom2 == target_geom_) other = c.geom1;
    if (other >= 0 && m_->body_rootid[m_->geom_bodyid[other]] == robot_body_) return true;
  }
  return false;
}

void World::apply_script() {
  const double t = d_->time;
  // This frame's simulated interval (step_frame): [t, t + dt), whole physics steps.
  const double steps_per_frame = 1.0 / (scene_.options.fps * m_->opt.timestep);
  const double dt = static_cast<double>(std::max(1L, std::lround((frame_ + 1) * steps_per_frame) -
                                                         std::lround(frame_ * steps_per_frame))) *
                    m_->opt.timestep;
  // Lights: start from the model's values each frame, then apply every event that covers t.
  for (int l = 0; l < m_->nlight; ++l) {
    double f = 1.0, ox = 0, oy = 0;
    bool on = true;
    for (const auto& e : scene_.events) {
      if (e.light != l || t < e.t || t >= e.t + e.duration) continue;
      if (e.kind == "light_off") on = false;
      if (e.kind == "light_dim") f *= 1.0 - (1.0 - e.p1) * smooth_window(t, e.t, e.duration, 0.7);
      if (e.kind == "light_move") {
        const double s = std::sin(kPi * (t - e.t) / e.duration);
        ox += e.p1 * s;
        oy += e.p2 * s;
      }
    }
    m_->light_active[l] = on ? 1 : 0;
    for (int k = 0; k < 3; ++k) m_->light_diffuse[3 * l + k] = static_cast<float>(light_base_diffuse_[3 * l + k] * f);
    m_->light_pos[3 * l + 0] = light_base_pos_[3 * l + 0] + ox;
    m_->light_pos[3 * l + 1] = light_base_pos_[3 * l + 1] + oy;
  }
  // Pushes: a velocity kick to the target in the frame whose interval its time falls in (one frame
  // always: the intervals tile time; a window of 1 / fps after the event missed frames 34 ms apart).
  if (target_qvel_ >= 0) {
    for (const auto& e : scene_.events) {
      if (e.kind != "push" || e.t < t || e.t >= t + dt) continue;
      d_->qvel[target_qvel_ + 0] = e.p2 * std::cos(e.p1);
      d_->qvel[target_qvel_ + 1] = e.p2 * std::sin(e.p1);
    }
  }
  // The occluder slides across the line from the scene's camera to the target.
  if (occluder_mocap_ >= 0) {
    double* pos = d_->mocap_pos + 3 * occluder_mocap_;
    double* quat = d_->mocap_quat + 4 * occluder_mocap_;
    pos[0] = 0;
    pos[1] = 0;
    pos[2] = -3;
    const int cam = camera();
    for (const auto& e : scene_.events) {
      if (e.kind != "occluder" || cam < 0 || t < e.t || t >= e.t + e.duration) continue;
      const double* c = d_->cam_xpos + 3 * cam;
      const cv::Vec3d p = target_position();
      const double dx = p[0] - c[0], dy = p[1] - c[1];
      const double n = std::max(1e-6, std::hypot(dx, dy));
      const double nx = -dy / n, ny = dx / n;
      const double s = e.p1 * (-0.9 + 1.8 * (t - e.t) / e.duration);
      pos[0] = c[0] + e.p2 * dx + s * nx;
      pos[1] = c[1] + e.p2 * dy + s * ny;
      pos[2] = 0.6;
      const double yaw = std::atan2(ny, nx);
      quat[0] = std::cos(yaw / 2);
      quat[1] = quat[2] = 0;
      quat[3] = std::sin(yaw / 2);
    }
  }
}

void World::autopilot() {
  if (robot_body_ < 0 || act_left_ < 0) return;
  const double t = d_->time;
  const Pose2 r = robot_pose();
  if (t >= way_until_ || std::hypot(way_x_ - r.x, way_y_ - r.y) < 0.3) {
    SceneRng rng(script_seed_, 0xA0700000ull + static_cast<uint64_t>(frame_));
    if (rng.chance(0.45)) {
      const cv::Vec3d p = target_position();
      way_x_ = std::clamp(p[0] + rng.uniform(-0.6, 0.6), -1.5, 1.5);
      way_y_ = std::clamp(p[1] + rng.uniform(-0.6, 0.6), -1.5, 1.5);
    } else {
      way_x_ = rng.uniform(-1.5, 1.5);
      way_y_ = rng.uniform(-1.5, 1.5);
    }
    way_until_ = t + rng.uniform(3.0, 7.0);
  }
  double e = std::atan2(way_y_ - r.y, way_x_ - r.x) - r.yaw;
  e = std::remainder(e, 2 * kPi);
  const double w = std::clamp(2.0 * e, -2.0, 2.0);
  const double v = 0.35 * std::max(0.0, std::cos(e));
  set_wheel_speeds((v - w * kWheelBase / 2) / kWheelRadius, (v + w * kWheelBase / 2) / kWheelRadius);
}

void World::move_handheld() {
  if (hand_mocap_ < 0 || scene_.cam_path.size() < 63) return;
  const double t = d_->time;
  const auto& P = scene_.cam_path;
  auto wave = [&](size_t base, int n) {
    double s = 0;
    for (int k = 0; k < n; ++k) s += P[base + 3 * k] * std::sin(P[base + 3 * k + 1] * t + P[base + 3 * k + 2]);
    return s;
  };
  double c[3] = {std::clamp(wave(0, 3), -1.8, 1.8), std::clamp(wave(9, 3), -1.8, 1.8),
                 std::clamp(1.1 + wave(18, 3), 0.5, 1.8)};
  const cv::Vec3d p = target_position();
  double g[3] = {p[0] + wave(27, 2), p[1] + wave(33, 2), p[2] + wave(39, 2)};
  // Keep a hand-held distance from the target.
  double hx = c[0] - p[0], hy = c[1] - p[1];
  const double hd = std::hypot(hx, hy);
  if (hd < 0.8) {
    const double k = 0.8 / std::max(hd, 1e-6);
    c[0] = std::clamp(p[0] + hx * k, -1.9, 1.9);
    c[1] = std::clamp(p[1] + hy * k, -1.9, 1.9);
  }
  double fx = g[0] - c[0], fy = g[1] - c[1], fz = g[2] - c[2];
  double yaw = std::atan2(fy, fx), pitch = std::atan2(fz, std::hypot(fx, fy));
  for (const auto& e : scene_.events)
    if (e.kind == "look_away") yaw += e.p1 * smooth_window(t, e.t, e.duration, 0.6);
  yaw += wave(45, 3);
  pitch += wave(54, 3);
  const double f[3] = {std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw), std::sin(pitch)};
  // Camera frame: looks along -z, y up, x right.
  double x[3] = {f[1], -f[0], 0};  // f x (0,0,1)
  const double xn = std::max(1e-9, std::hypot(x[0], x[1]));
  x[0] /= xn;
  x[1] /= xn;
  const double z[3] = {-f[0], -f[1], -f[2]};
  const double y[3] = {z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]};
  mjtNum mat[9] = {x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]};
  mju_mat2Quat(d_->mocap_quat + 4 * hand_mocap_, mat);
  for (int k = 0; k < 3; ++k) d_->mocap_pos[3 * hand_mocap_ + k] = c[k];
}

int World::frame_of(double t) const {
  const double spf = 1.0 / (scene_.options.fps * m_->opt.timestep);
  auto start = [&](long k) { return static_cast<double>(std::lround(k * spf)) * m_->opt.timestep; };
  long k = std::max(0L, static_cast<long>(std::floor(t * scene_.options.fps)));
  // Frame starts as whole physics steps (the world's own clock sums the steps, which can differ in the
  // last bits: only an event exactly on a frame's start could be placed one frame off).
  while (k > 0 && start(k) > t) --k;
  while (start(k + 1) <= t) ++k;
  return static_cast<int>(k);
}

int World::first_frame_from(double t) const {
  const double spf = 1.0 / (scene_.options.fps * m_->opt.timestep);
  const int k = frame_of(t);
  return static_cast<double>(std::lround(k * spf)) * m_->opt.timestep < t ? k + 1 : k;
}

void World::step_frame() {
  apply_script();
  if (autopilot_) autopilot();
  move_handheld();
  // Frame k ends at the physics step nearest k / fps, so that simulated time keeps to the frame rate
  // (whole steps of the same count per frame ran 34 ms frames at 30 fps, and every rate above 500 at
  // one 2 ms step) and event times map to the frames the manifest names.
  const double steps_per_frame = 1.0 / (scene_.options.fps * m_->opt.timestep);
  const long end = std::lround((frame_ + 1) * steps_per_frame);
  const int n = static_cast<int>(std::max(1L, end - std::lround(frame_ * steps_per_frame)));
  bumped_ = false;
  for (int i = 0; i < n; ++i) {
    mj_step(m_, d_);
    if (robot_body_ >= 0 && !bumped_) bumped_ = robot_touches_target();
  }
  ++frame_;
}

}  // namespace pvm::sim
