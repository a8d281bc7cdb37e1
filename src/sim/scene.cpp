// Scene generation: a seed -> the MJCF text of a room (textured floor, walls and ceiling, a window with
// sun light, ceiling spot lights), the target, distractors, the robot, the hand-held camera and the
// occluder panel, plus the script of events (light changes, pushes, occluder passes, look-aways).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "pvm/sim.h"
#include "sim/rng.h"

namespace pvm::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kHalfRoom = 2.0;  // the room is 4 x 4 m (the paper's 400 x 400 cm)
constexpr double kRoomHeight = 2.5;

struct Rgb {
  double r, g, b;
};

std::string rgb(const Rgb& c) { return fmt::format("{:.3f} {:.3f} {:.3f}", c.r, c.g, c.b); }

Rgb jitter(SceneRng& rng, Rgb c, double a) {
  auto j = [&](double v) { return std::clamp(v + rng.uniform(-a, a), 0.0, 1.0); };
  return {j(c.r), j(c.g), j(c.b)};
}

// Distractor colours: none of them green, so the target stays the only green thing in the room.
const Rgb kDistractorColors[] = {{0.80, 0.12, 0.10}, {0.15, 0.25, 0.80}, {0.90, 0.80, 0.15}, {0.92, 0.92, 0.90},
                                 {0.55, 0.20, 0.65}, {0.95, 0.50, 0.10}, {0.45, 0.30, 0.18}, {0.40, 0.40, 0.42},
                                 {0.10, 0.10, 0.12}, {0.85, 0.45, 0.60}};

// Floor: wood-like warm tones; walls: pale paints.
const Rgb kFloorColors[] = {
    {0.55, 0.38, 0.22}, {0.42, 0.28, 0.16}, {0.62, 0.50, 0.36}, {0.35, 0.33, 0.30}, {0.70, 0.62, 0.50}};
const Rgb kWallColors[] = {
    {0.85, 0.83, 0.78}, {0.75, 0.78, 0.82}, {0.82, 0.74, 0.66}, {0.70, 0.70, 0.68}, {0.88, 0.86, 0.70}};

struct Placed {
  double x, y, r;
};

bool free_spot(const std::vector<Placed>& taken, double x, double y, double r) {
  for (const auto& p : taken)
    if (std::hypot(p.x - x, p.y - y) < p.r + r + 0.1) return false;
  return true;
}

void add_events(SceneRng& rng, std::vector<SceneEvent>& ev, const SceneOptions& o, int spots) {
  const double D = o.duration;
  if (o.light_events) {
    // Light 0 is the sun (it dims: clouds); 1..spots are the ceiling spots (they switch, dim and move).
    for (int l = 0; l <= spots; ++l) {
      for (double t = rng.uniform(1.0, 8.0); t < D; t += rng.uniform(4.0, 12.0)) {
        SceneEvent e;
        e.t = t;
        e.light = l;
        const int k = l == 0 ? 1 : rng.integer(0, 2);
        if (k == 0) {
          e.kind = "light_off";
          e.duration = rng.uniform(1.0, 4.0);
        } else if (k == 1) {
          e.kind = "light_dim";
          e.duration = rng.uniform(2.0, 6.0);
          e.p1 = rng.uniform(0.15, 0.6);
        } else {
          e.kind = "light_move";
          e.duration = rng.uniform(3.0, 8.0);
          e.p1 = rng.uniform(-0.8, 0.8);
          e.p2 = rng.uniform(-0.8, 0.8);
        }
        ev.push_back(e);
      }
    }
  }
  if (o.target_pushes) {
    for (double t = rng.uniform(1.0, 4.0); t < D; t += rng.uniform(3.0, 8.0)) {
      ev.push_back({t, "push", -1, 0.0, rng.uniform(0.0, 2 * kPi), rng.uniform(0.4, 1.2)});
    }
  }
  if (o.occluder) {
    for (double t = rng.uniform(2.0, 6.0); t < D; t += rng.uniform(5.0, 12.0)) {
      const double dur = rng.uniform(1.5, 3.0);
      ev.push_back({t, "occluder", -1, dur, rng.chance(0.5) ? 1.0 : -1.0, rng.uniform(0.35, 0.6)});
      t += dur;
    }
  }
  if (o.camera == CameraMode::kHandheld) {
    for (double t = rng.uniform(3.0, 8.0); t < D; t += rng.uniform(6.0, 14.0)) {
      const double dur = rng.uniform(1.5, 4.0);
      const double a = rng.uniform(70.0, 140.0) * kPi / 180.0;
      ev.push_back({t, "look_away", -1, dur, rng.chance(0.5) ? a : -a, 0.0});
      t += dur;
    }
  }
  std::stable_sort(ev.begin(), ev.end(), [](const SceneEvent& a, const SceneEvent& b) { return a.t < b.t; });
}

}  // namespace

TargetKind parse_target(const std::string& s, const std::string& option) {
  if (s == "ball") return TargetKind::kBall;
  if (s == "box") return TargetKind::kBox;
  if (s == "cylinder") return TargetKind::kCylinder;
  throw UsageError(
      fmt::format("{} '{}' is not a known object — use ball (the green ball), box or cylinder", option, s));
}

CameraMode parse_camera(const std::string& s, const std::string& option) {
  if (s == "robot") return CameraMode::kRobot;
  if (s == "handheld") return CameraMode::kHandheld;
  throw UsageError(
      fmt::format("{} '{}' is not a known camera — use robot (the robot's forward camera) or "
                  "handheld (a wandering, shaking hand-held camera)",
                  option, s));
}

std::string to_string(TargetKind t) {
  switch (t) {
    case TargetKind::kBall:
      return "ball";
    case TargetKind::kBox:
      return "box";
    case TargetKind::kCylinder:
      return "cylinder";
  }
  return "?";
}

std::string to_string(CameraMode c) { return c == CameraMode::kRobot ? "robot" : "handheld"; }

Scene make_scene(const SceneOptions& o) {
  if (o.width < 8 || o.height < 8 || o.width > 4096 || o.height > 4096) {
    throw SimError(fmt::format("render size {}x{} is outside 8..4096 pixels — choose a size such as 96 or 320x240",
                               o.width, o.height));
  }
  if (!(o.fps >= 1 && o.fps <= 1000)) {
    throw SimError(fmt::format("frame rate {} is outside 1..1000 frames/s — use e.g. 20", o.fps));
  }
  Scene sc;
  sc.options = o;
  SceneRng rng(o.seed, 0x5CE7E);
  std::string x;
  x.reserve(16384);
  auto add = [&](const std::string& s) {
    x += s;
    x += '\n';
  };

  const Rgb floor_c = jitter(rng, kFloorColors[rng.integer(0, 4)], 0.05);
  const Rgb floor_c2 = jitter(rng, {floor_c.r * 0.8, floor_c.g * 0.8, floor_c.b * 0.8}, 0.03);
  const Rgb wall_c = jitter(rng, kWallColors[rng.integer(0, 4)], 0.04);
  const Rgb wall_c2 = jitter(rng, {wall_c.r * 0.9, wall_c.g * 0.9, wall_c.b * 0.9}, 0.03);
  const int floor_style = rng.integer(0, 1), wall_style = rng.integer(0, 2);

  add(fmt::format("<mujoco model=\"pvm_room_{}\">", o.seed));
  add("  <compiler angle=\"radian\"/>");
  add("  <option timestep=\"0.002\" integrator=\"implicit\"/>");
  add("  <statistic extent=\"3\" center=\"0 0 1\"/>");
  add("  <visual>");
  add(fmt::format("    <global offwidth=\"{}\" offheight=\"{}\"/>", o.width, o.height));
  // No multisampling: segmentation ids must not be blended at the edges.
  add("    <quality shadowsize=\"1024\" offsamples=\"0\" numslices=\"40\" numstacks=\"28\"/>");
  add("    <map znear=\"0.003\" zfar=\"10\"/>");
  add("    <headlight ambient=\"0.18 0.18 0.18\" diffuse=\"0.22 0.22 0.22\" specular=\"0 0 0\"/>");
  add("  </visual>");
  add("  <asset>");
  add(
      fmt::format("    <texture name=\"floor_tex\" type=\"2d\" builtin=\"{}\" rgb1=\"{}\" rgb2=\"{}\" width=\"256\" "
                  "height=\"256\" mark=\"random\" random=\"0.08\" markrgb=\"{}\"/>",
                  floor_style == 0 ? "checker" : "gradient", rgb(floor_c), rgb(floor_c2),
                  rgb({floor_c.r * 0.6, floor_c.g * 0.6, floor_c.b * 0.6})));
  add(fmt::format("    <material name=\"floor_mat\" texture=\"floor_tex\" texrepeat=\"{} {}\"/>", rng.integer(3, 8),
                  rng.integer(3, 8)));
  const char* wall_builtin[] = {"checker", "gradient", "flat"};
  add(fmt::format(
      "    <texture name=\"wall_tex\" type=\"2d\" builtin=\"{}\" rgb1=\"{}\" rgb2=\"{}\" width=\"128\" "
      "height=\"128\" mark=\"random\" random=\"0.03\" markrgb=\"{}\"/>",
      wall_builtin[wall_style], rgb(wall_c), rgb(wall_c2), rgb({wall_c.r * 0.7, wall_c.g * 0.7, wall_c.b * 0.7})));
  add(fmt::format("    <material name=\"wall_mat\" texture=\"wall_tex\" texrepeat=\"{} {}\"/>", rng.integer(1, 6),
                  rng.integer(1, 3)));
  add("    <texture name=\"panel_tex\" type=\"cube\" builtin=\"checker\" rgb1=\"0.9 0.9 0.85\" rgb2=\"0.3 0.2 0.5\" "
      "width=\"64\" height=\"64\"/>");
  add("    <material name=\"panel_mat\" texture=\"panel_tex\" texrepeat=\"2 2\"/>");
  add("    <texture name=\"robot_tex\" type=\"cube\" builtin=\"flat\" rgb1=\"0.25 0.25 0.28\" width=\"16\" "
      "height=\"16\" mark=\"edge\" markrgb=\"0.9 0.9 0.9\"/>");
  add("    <material name=\"robot_mat\" texture=\"robot_tex\"/>");
  add("    <material name=\"window_mat\" rgba=\"0.85 0.92 1 1\" emission=\"0.9\"/>");
  add("    <material name=\"lamp_mat\" rgba=\"1 1 0.95 1\" emission=\"1\"/>");
  add("  </asset>");

  add("  <worldbody>");
  const double L = kHalfRoom, H = kRoomHeight;
  add(fmt::format(
      "    <geom name=\"floor\" type=\"plane\" size=\"{} {} 0.1\" material=\"floor_mat\" friction=\"1 0.005 "
      "0.0001\"/>",
      L, L));
  // Walls and ceiling: planes facing into the room (their collision is the infinite plane: a wall).
  add(fmt::format(
      "    <geom name=\"wall_px\" type=\"plane\" pos=\"{} 0 {}\" xyaxes=\"0 -1 0 0 0 1\" size=\"{} {} 0.1\" "
      "material=\"wall_mat\"/>",
      L, H / 2, L, H / 2));
  add(
      fmt::format("    <geom name=\"wall_nx\" type=\"plane\" pos=\"{} 0 {}\" xyaxes=\"0 1 0 0 0 1\" size=\"{} {} 0.1\" "
                  "material=\"wall_mat\"/>",
                  -L, H / 2, L, H / 2));
  add(
      fmt::format("    <geom name=\"wall_py\" type=\"plane\" pos=\"0 {} {}\" xyaxes=\"1 0 0 0 0 1\" size=\"{} {} 0.1\" "
                  "material=\"wall_mat\"/>",
                  L, H / 2, L, H / 2));
  add(fmt::format(
      "    <geom name=\"wall_ny\" type=\"plane\" pos=\"0 {} {}\" xyaxes=\"-1 0 0 0 0 1\" size=\"{} {} 0.1\" "
      "material=\"wall_mat\"/>",
      -L, H / 2, L, H / 2));
  add(
      fmt::format("    <geom name=\"ceiling\" type=\"plane\" pos=\"0 0 {}\" xyaxes=\"1 0 0 0 -1 0\" size=\"{} {} 0.1\" "
                  "rgba=\"0.9 0.9 0.9 1\" contype=\"0\" conaffinity=\"0\"/>",
                  H, L, L));

  // The window: a bright emissive pane on one wall, the sun shining in from that side (no shadow: a
  // directional light's shadow map streaks the ball).
  const int window_wall = rng.integer(0, 3);
  const double wdir[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  const double wx = wdir[window_wall][0], wy = wdir[window_wall][1];
  const double along = rng.uniform(-1.0, 1.0);
  for (int pane = 0; pane < 2; ++pane) {
    const double off = along + (pane == 0 ? -0.45 : 0.45);
    const double px = wx != 0 ? wx * (L - 0.01) : off, py = wy != 0 ? wy * (L - 0.01) : off;
    add(
        fmt::format("    <geom name=\"window{}\" type=\"box\" pos=\"{:.3f} {:.3f} 1.45\" size=\"{} {} 0.5\" "
                    "material=\"window_mat\" contype=\"0\" conaffinity=\"0\"/>",
                    pane, px, py, wx != 0 ? 0.005 : 0.4, wy != 0 ? 0.005 : 0.4));
  }
  const double sun_el = rng.uniform(0.5, 0.9);
  const Rgb sun = jitter(rng, {0.45, 0.43, 0.38}, 0.05);
  add(
      fmt::format("    <light name=\"sun\" directional=\"true\" castshadow=\"false\" pos=\"{:.3f} {:.3f} 2.2\" "
                  "dir=\"{:.3f} {:.3f} {:.3f}\" diffuse=\"{}\" specular=\"0.1 0.1 0.1\"/>",
                  wx * 1.9, wy * 1.9, -wx * std::cos(sun_el), -wy * std::cos(sun_el), -std::sin(sun_el), rgb(sun)));
  const int spots = rng.integer(2, 3);
  for (int s = 0; s < spots; ++s) {
    const double sx = rng.uniform(-1.3, 1.3), sy = rng.uniform(-1.3, 1.3);
    const Rgb c = jitter(rng, {0.65, 0.63, 0.58}, 0.08);
    add(fmt::format(
        "    <light name=\"spot{}\" pos=\"{:.3f} {:.3f} {:.3f}\" dir=\"{:.3f} {:.3f} -1\" cutoff=\"{:.1f}\" "
        "exponent=\"{:.1f}\" diffuse=\"{}\" specular=\"0.3 0.3 0.3\" castshadow=\"{}\" "
        "attenuation=\"1 0 0\"/>",
        s, sx, sy, H - 0.1, rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(50, 70), rng.uniform(2, 10),
        rgb(c), o.shadows && s == 0 ? "true" : "false"));
    add(
        fmt::format("    <geom name=\"lamp{}\" type=\"cylinder\" pos=\"{:.3f} {:.3f} {:.3f}\" size=\"0.12 0.02\" "
                    "material=\"lamp_mat\" contype=\"0\" conaffinity=\"0\"/>",
                    s, sx, sy, H - 0.02));
  }
  sc.lights = 1 + spots;

  std::vector<Placed> taken;
  // The robot's start (Experiment 3's fixed spot) is kept free.
  taken.push_back({kApproachStart.x, kApproachStart.y, 0.25});
  // The target.
  double tx = 0, ty = 0;
  for (int tries = 0; tries < 100; ++tries) {
    tx = rng.uniform(-1.5, 1.5);
    ty = rng.uniform(-1.5, 1.5);
    if (free_spot(taken, tx, ty, 0.25)) break;
  }
  const Rgb green = jitter(rng, {0.12, 0.62, 0.16}, 0.04);
  add(fmt::format("    <body name=\"target\" pos=\"{:.3f} {:.3f} 0.3\">", tx, ty));
  add("      <freejoint name=\"target_joint\"/>");
  switch (o.target) {
    case TargetKind::kBall:
      sc.target_radius = 0.2;
      sc.target_color = "green";
      add(
          fmt::format("      <geom name=\"target\" type=\"sphere\" size=\"0.2\" mass=\"0.6\" rgba=\"{} 1\" "
                      "friction=\"0.8 0.02 0.002\" condim=\"6\"/>",
                      rgb(green)));
      break;
    case TargetKind::kBox:
      sc.target_radius = 0.15;
      sc.target_color = "orange";
      add("      <geom name=\"target\" type=\"box\" size=\"0.15 0.15 0.15\" mass=\"0.8\" rgba=\"0.95 0.45 0.05 1\"/>");
      break;
    case TargetKind::kCylinder:
      sc.target_radius = 0.15;
      sc.target_color = "blue";
      add("      <geom name=\"target\" type=\"cylinder\" size=\"0.12 0.15\" mass=\"0.8\" rgba=\"0.1 0.3 0.9 1\"/>");
      break;
  }
  add("    </body>");
  taken.push_back({tx, ty, sc.target_radius});

  // Distractors: other shapes, other colours, free to be pushed around.
  const int nd = o.distractors >= 0 ? o.distractors : rng.integer(3, 6);
  sc.distractors = 0;  // those placed (one that finds no free spot is left out)
  // The target's colour, which no distractor may share (an orange box beside the orange box target).
  const Rgb target_rgb = o.target == TargetKind::kBall  ? green
                         : o.target == TargetKind::kBox ? Rgb{0.95, 0.45, 0.05}
                                                        : Rgb{0.1, 0.3, 0.9};
  for (int i = 0; i < nd; ++i) {
    const int type = rng.integer(0, 3);
    const double s = rng.uniform(0.07, 0.2);
    double dx = 0, dy = 0;
    bool ok = false;
    for (int tries = 0; tries < 200 && !ok; ++tries) {
      dx = rng.uniform(-1.7, 1.7);
      dy = rng.uniform(-1.7, 1.7);
      ok = free_spot(taken, dx, dy, s * 1.5);
      if (ok && o.clear_approach_field) {
        const double rx = dx - kApproachStart.x, ry = dy - kApproachStart.y;
        if (std::hypot(rx, ry) < 1.6 && std::abs(std::atan2(ry, rx)) < 55.0 * kPi / 180.0) ok = false;
      }
    }
    if (!ok) continue;
    taken.push_back({dx, dy, s * 1.5});
    ++sc.distractors;
    // A colour near the target's is replaced by the next in the list (no other draw: the ball's scenes,
    // whose distractor colours are all far from green, are as they were).
    int ci = rng.integer(0, 9);
    auto near_target = [&](const Rgb& k) {
      return std::hypot(k.r - target_rgb.r, k.g - target_rgb.g, k.b - target_rgb.b) < 0.3;
    };
    while (near_target(kDistractorColors[ci])) ci = (ci + 1) % 10;
    const Rgb c = jitter(rng, kDistractorColors[ci], 0.06);
    std::string geom;
    double z = s;
    switch (type) {
      case 0: {
        const double hz = s * rng.uniform(0.8, 2.5);
        geom = fmt::format("type=\"box\" size=\"{:.3f} {:.3f} {:.3f}\"", s, s * rng.uniform(0.6, 1.4), hz);
        z = hz;
        break;
      }
      case 1: {
        const double h = s * rng.uniform(0.8, 3.0);
        geom = fmt::format("type=\"cylinder\" size=\"{:.3f} {:.3f}\"", s * 0.8, h);
        z = h;
        break;
      }
      case 2:
        geom = fmt::format("type=\"capsule\" size=\"{:.3f} {:.3f}\" euler=\"0 1.5708 {:.3f}\"", s * 0.5, s * 1.2,
                           rng.uniform(0, kPi));
        z = s * 0.5;
        break;
      default:
        geom = fmt::format("type=\"sphere\" size=\"{:.3f}\"", s * 0.7);
        z = s * 0.7;
        break;
    }
    add(fmt::format("    <body name=\"distractor{}\" pos=\"{:.3f} {:.3f} {:.3f}\" euler=\"0 0 {:.3f}\">", i, dx, dy,
                    z + 0.005, rng.uniform(0, kPi)));
    add("      <freejoint/>");
    add(fmt::format("      <geom name=\"distractor{}\" {} rgba=\"{} 1\" mass=\"1\"/>", i, geom, rgb(c)));
    add("    </body>");
  }

  // The robot: a 30 cm chassis on two motored wheels and a frictionless caster, a forward camera on
  // the nose tilted down a little, with a wide (80 degree) field of view.
  add(fmt::format("    <body name=\"robot\" pos=\"{} {} 0\">", kApproachStart.x, kApproachStart.y));
  add("      <freejoint name=\"robot_joint\"/>");
  add("      <geom name=\"chassis\" type=\"box\" pos=\"0 0 0.085\" size=\"0.15 0.1 0.045\" mass=\"2\" "
      "material=\"robot_mat\"/>");
  add("      <geom name=\"caster\" type=\"sphere\" pos=\"-0.11 0 0.025\" size=\"0.025\" mass=\"0.05\" condim=\"1\" "
      "rgba=\"0.6 0.6 0.6 1\"/>");
  add("      <camera name=\"robot_cam\" pos=\"0.151 0 0.12\" xyaxes=\"0 -1 0 0.2588 0 0.9659\" fovy=\"80\"/>");
  for (int side = 0; side < 2; ++side) {
    const double y = side == 0 ? World::kWheelBase / 2 : -World::kWheelBase / 2;
    add(fmt::format("      <body name=\"wheel_{}\" pos=\"0 {:.3f} {}\">", side == 0 ? "left" : "right", y,
                    World::kWheelRadius));
    add(fmt::format(
        "        <joint name=\"wheel_{}\" type=\"hinge\" axis=\"0 1 0\" damping=\"0.01\" armature=\"0.002\"/>",
        side == 0 ? "left" : "right"));
    add(
        fmt::format("        <geom type=\"cylinder\" size=\"{} 0.015\" euler=\"1.5708 0 0\" mass=\"0.2\" "
                    "friction=\"1.2 0.01 0.001\" rgba=\"0.1 0.1 0.1 1\"/>",
                    World::kWheelRadius));
    add("      </body>");
  }
  add("    </body>");

  // The hand-held camera and the occluder panel are mocap bodies moved by the script (no collisions).
  add("    <body name=\"hand\" mocap=\"true\" pos=\"0 -1.5 1.2\">");
  add("      <camera name=\"hand_cam\" fovy=\"60\"/>");
  add("    </body>");
  add("    <body name=\"occluder\" mocap=\"true\" pos=\"0 0 -3\">");
  add("      <geom name=\"occluder\" type=\"box\" size=\"0.3 0.015 0.6\" material=\"panel_mat\" contype=\"0\" "
      "conaffinity=\"0\"/>");
  add("    </body>");
  add("  </worldbody>");
  add("  <actuator>");
  add(fmt::format(
      "    <velocity name=\"left\" joint=\"wheel_left\" kv=\"0.6\" ctrlrange=\"{0} {1}\" ctrllimited=\"true\"/>",
      -World::kMaxWheelSpeed, World::kMaxWheelSpeed));
  add(fmt::format(
      "    <velocity name=\"right\" joint=\"wheel_right\" kv=\"0.6\" ctrlrange=\"{0} {1}\" ctrllimited=\"true\"/>",
      -World::kMaxWheelSpeed, World::kMaxWheelSpeed));
  add("  </actuator>");
  add("</mujoco>");
  sc.mjcf = std::move(x);

  // The hand-held camera's path: per axis three sinusoids (amplitude, angular frequency, phase) for the
  // position, two for the gaze offset, three fast ones for the shake (see World::move_handheld).
  auto push3 = [&](double a0, double a1, double f0, double f1) {
    sc.cam_path.push_back(rng.uniform(a0, a1));
    sc.cam_path.push_back(rng.uniform(f0, f1));
    sc.cam_path.push_back(rng.uniform(0, 2 * kPi));
  };
  for (int axis = 0; axis < 3; ++axis)
    for (int k = 0; k < 3; ++k) push3(axis == 2 ? 0.05 : 0.25, axis == 2 ? 0.2 : 0.6, 0.05, 0.5);
  for (int axis = 0; axis < 3; ++axis)
    for (int k = 0; k < 2; ++k) push3(0.1, 0.45, 0.1, 0.7);
  for (int axis = 0; axis < 2; ++axis)
    for (int k = 0; k < 3; ++k) push3(0.002, 0.01, 25.0, 55.0);

  SceneRng erng(o.seed, 0xE7E47);
  add_events(erng, sc.events, o, spots);
  return sc;
}

}  // namespace pvm::sim
