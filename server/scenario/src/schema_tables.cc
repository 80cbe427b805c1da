// The field tables of the scenario, model-file and Monte Carlo schema
// (schema.h). Keys are listed in the order the unknown-key error lists
// them; `range` is text for what a struct's Validate() checks, `bounds` and
// `values` are checked by the reader itself.
#include "schema_blocks.h"

namespace servobench::server::schema {
namespace {

std::vector<Field> IntrinsicFields() {
  return {
      {.key = "fx_px", .type = "number", .unit = "px", .default_text = "700", .range = "> 0",
       .meaning = "focal length along x (ZED-like)"},
      {.key = "fy_px", .type = "number", .unit = "px", .default_text = "700", .range = "> 0",
       .meaning = "focal length along y"},
      {.key = "cx_px", .type = "number", .unit = "px", .default_text = "640", .range = "finite",
       .meaning = "principal point x"},
      {.key = "cy_px", .type = "number", .unit = "px", .default_text = "360", .range = "finite",
       .meaning = "principal point y"},
      {.key = "width_px", .type = "integer", .unit = "px", .default_text = "1280", .range = ">= 1",
       .meaning = "image width; a point outside the image is lost"},
      {.key = "height_px", .type = "integer", .unit = "px", .default_text = "720", .range = ">= 1",
       .meaning = "image height"},
      {.key = "distortion", .type = "[5]", .unit = "", .default_text = "[0, 0, 0, 0, 0]", .range = "finite",
       .meaning = "OpenCV k1, k2, p1, p2, k3"},
  };
}

std::vector<Field> Concat(std::vector<Field> a, const std::vector<Field>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

}  // namespace

// ------------------------------------------------------------- scenario

const Block& ScenarioRoot() {
  static const Block b{"scenario", {
      {.key = "name", .type = "string", .default_text = "file stem (`scenario` when parsed from text)",
       .meaning = "name in reports"},
      {.key = "description", .type = "string", .default_text = "\"\"", .meaning = "free text"},
      {.key = "seed", .type = "integer", .default_text = "1", .range = "[0, 2^64 - 1]",
       .meaning = "base seed of all noise; `servobench run --seed` overrides"},
      {.key = "threads", .type = "integer", .default_text = "0",
       .meaning = "worker threads for perception + control; 0 = automatic (one per 16 vehicles, at most the number "
                  "of cores). Results do not depend on it",
       .bounds = Bounds::Closed(0, 1024)},
      {.key = "world", .type = "map", .default_text = "see `world`", .meaning = "rates, gravity, ground"},
      {.key = "metrics", .type = "map", .default_text = "see `metrics`", .meaning = "how segments are scored"},
      {.key = "targets", .type = "list", .default_text = "**required**", .range = ">= 1",
       .meaning = "visual targets"},
      {.key = "mission", .type = "list", .default_text = "none", .range = ">= 1 segment",
       .meaning = "default mission of vehicles without their own"},
      {.key = "vehicles", .type = "list", .default_text = "**required**", .range = ">= 1, at most 10000 after "
       "`replicate`", .meaning = "the vehicles"},
  }};
  return b;
}

const Block& World() {
  static const Block b{"world", {
      {.key = "physics_rate_hz", .type = "number", .unit = "Hz", .default_text = "1000",
       .range = "a whole multiple of `control_rate_hz`", .meaning = "physics steps per second",
       .bounds = Bounds::Closed(1.0, 1e6)},
      {.key = "control_rate_hz", .type = "number", .unit = "Hz", .default_text = "100 (the paper's h = 0.01 s)",
       .meaning = "control ticks per second", .bounds = Bounds::Closed(0.1, 1e4)},
      {.key = "gravity_mps2", .type = "number", .unit = "m/s²", .default_text = "9.81", .range = ">= 0",
       .meaning = "magnitude, pointing -z"},
      {.key = "ground", .type = "bool", .default_text = "true",
       .meaning = "a ground plane; touching it crashes a vehicle"},
      {.key = "ground_height_m", .type = "number", .unit = "m", .default_text = "0", .range = "finite",
       .meaning = "height of the ground plane"},
  }};
  return b;
}

const Block& Metrics() {
  static const Block b{"metrics", {
      {.key = "settle_tolerance_px", .type = "number", .unit = "px", .default_text = "2",
       .meaning = "`settle_time_s`: first time after which `feature_rms_px` stays below this to the segment end",
       .bounds = Bounds::Positive()},
      {.key = "steady_state_window_s", .type = "number", .unit = "s", .default_text = "1",
       .meaning = "`steady_state_px` = mean `feature_rms_px` over the last this-many seconds of a segment",
       .bounds = Bounds::Positive()},
      {.key = "converged_px", .type = "number", .unit = "px", .default_text = "2",
       .meaning = "a segment is `converged` when settled and `steady_state_px` is below this",
       .bounds = Bounds::Positive()},
  }};
  return b;
}

const Block& TargetEntry() {
  static const Block b{"targets[i]", {
      {.key = "name", .type = "string", .default_text = "`target<i>`", .range = "unique",
       .meaning = "referenced by `vehicles[].target`"},
      {.key = "type", .type = "enum", .default_text = "`square`", .meaning = "how the points are given",
       .values = {"square", "points"}},
      {.key = "side_m", .type = "number", .unit = "m", .default_text = "**required** for `square`",
       .meaning = "side of the square marker (4 corners)", .bounds = Bounds::Positive()},
      {.key = "points_m", .type = "list of [x, y, z]", .unit = "m", .default_text = "**required** for `points`",
       .range = ">= 4, coplanar, not collinear",
       .meaning = "points in the target frame T; use z = 0 (the plane whose normal is +z_T)"},
      {.key = "position_m", .type = "[3]", .unit = "m", .default_text = "**required**",
       .meaning = "target centre (origin of T) in the world"},
      {.key = "normal_yaw_deg", .type = "number", .unit = "deg", .default_text = "180",
       .meaning = "world yaw of the target normal (+z_T), horizontal; 180 faces -x",
       .bounds = Bounds::Closed(-360.0, 360.0)},
  }};
  return b;
}

const Block& MissionSegment() {
  static const Block b{"mission[i]", {
      {.key = "name", .type = "string", .default_text = "`segment<i>`", .meaning = "name in the metrics"},
      {.key = "duration_s", .type = "number", .unit = "s", .default_text = "**required**",
       .meaning = "how long the goal is held", .bounds = Bounds::Positive()},
      {.key = "goal", .type = "map", .default_text = "all defaults",
       .meaning = "the goal pose (convention above), see `mission[i].goal`"},
  }};
  return b;
}

const Block& Goal() {
  static const Block b{"mission[i].goal", {
      {.key = "distance_m", .type = "number", .unit = "m", .default_text = "1.3", .meaning = "along the target normal",
       .bounds = Bounds::Positive()},
      {.key = "left_m", .type = "number", .unit = "m", .default_text = "0", .meaning = "along the viewer's left (+y_B)"},
      {.key = "up_m", .type = "number", .unit = "m", .default_text = "0", .meaning = "along world z"},
      {.key = "yaw_deg", .type = "number", .unit = "deg", .default_text = "0",
       .meaning = "added to the facing yaw, counter-clockwise seen from above",
       .bounds = Bounds::Closed(-180.0, 180.0)},
  }};
  return b;
}

const Block& VehicleEntry() {
  static const Block b{"vehicles[i]", {
      {.key = "name", .type = "string", .default_text = "`vehicle<i>`", .range = "unique", .meaning = "name in reports"},
      {.key = "target", .type = "name or index",
       .default_text = "required when there are several targets; else the only one",
       .meaning = "the target this vehicle servoes on"},
      {.key = "model", .type = "enum", .default_text = "`quadrotor`",
       .meaning = "`quadrotor` (rigid body, rotors, controller) or `kinematic` (an ideal 6-DoF camera that follows the "
                  "IBVS twist exactly; `body`, `rotors`, `mpc`, `pid` are then unused)",
       .values = {"quadrotor", "kinematic"}},
      {.key = "initial", .type = "map", .default_text = "hover at the first mission goal", .meaning = "where it starts"},
      {.key = "body", .type = "map", .default_text = "see `body`", .meaning = "**the truth**: rigid body"},
      {.key = "rotors", .type = "map", .default_text = "see `rotors`", .meaning = "**the truth**: rotors"},
      {.key = "camera", .type = "map", .default_text = "see `camera`", .meaning = "**the truth**: camera"},
      {.key = "estimate_noise", .type = "map", .default_text = "no noise",
       .meaning = "**the truth**: noise of the state estimate"},
      {.key = "controller", .type = "map", .default_text = "`ibvs_mpc` with defaults",
       .meaning = "the controller and **what it believes**"},
      {.key = "mission", .type = "list", .default_text = "the top-level `mission`",
       .meaning = "this vehicle's own mission; one of the two is required"},
      {.key = "replicate", .type = "map", .default_text = "none",
       .meaning = "expand this entry into a grid of vehicles, see `replicate`"},
  }};
  return b;
}

const Block& Initial() {
  static const Block b{"vehicles[i].initial", {
      {.key = "position_m", .type = "[3]", .unit = "m", .default_text = "", .meaning = "body origin in the world"},
      {.key = "velocity_mps", .type = "[3]", .unit = "m/s", .default_text = "[0, 0, 0]", .meaning = "world frame"},
      {.key = "rpy_deg", .type = "[3]", .unit = "deg", .default_text = "[0, 0, 0]",
       .range = "roll, pitch in [-90, 90], yaw in [-180, 180]", .meaning = "ZYX Euler angles of the body"},
      {.key = "body_rates_dps", .type = "[3]", .unit = "deg/s", .default_text = "[0, 0, 0]", .meaning = "body frame"},
      {.key = "goal", .type = "map", .default_text = "the first mission segment's goal, when `position_m` is not given",
       .meaning = "start at a goal pose relative to the target (the keys of `mission[i].goal`); not with "
                  "`position_m` or `rpy_deg`"},
  }};
  return b;
}

const Block& Body() {
  static const Block b{"vehicles[i].body", {
      {.key = "mass_kg", .type = "number", .unit = "kg", .default_text = "1.5", .range = "> 0", .meaning = "mass"},
      {.key = "inertia_kgm2", .type = "[3]", .unit = "kg m²", .default_text = "[0.034, 0.046, 0.080]",
       .range = "each > 0; triangle inequality (each <= sum of the other two) unless `allow_nonphysical_inertia`",
       .meaning = "principal moments of inertia about x_B, y_B, z_B"},
      {.key = "allow_nonphysical_inertia", .type = "bool", .default_text = "false",
       .meaning = "skip the triangle inequality (for the paper's values)"},
      {.key = "linear_drag_ns_per_m", .type = "number", .unit = "N/(m/s)", .default_text = "0", .range = ">= 0",
       .meaning = "drag force -c v_W"},
      {.key = "collision_half_extents_m", .type = "[3]", .unit = "m", .default_text = "[0.2, 0.2, 0.05]",
       .range = "each > 0", .meaning = "contact box"},
  }};
  return b;
}

const Block& Rotors() {
  static const Block b{"vehicles[i].rotors", {
      {.key = "layout", .type = "enum", .default_text = "`x`",
       .meaning = "symmetric frame, PX4 rotor order (common/rotor_geometry.h); not with `list`",
       .values = {"x", "plus"}},
      {.key = "arm_length_m", .type = "number", .unit = "m", .default_text = "0.25", .range = "> 0",
       .meaning = "a_l, centre to rotor axis; not with `list`"},
      {.key = "list", .type = "list", .default_text = "none (`layout`)",
       .range = "4 rotors, see `rotors.list[j]`",
       .meaning = "explicit geometry: each rotor's position and spin, in the order of the rotor commands"},
      {.key = "yaw_moment_per_thrust_m", .type = "number", .unit = "N m / N", .default_text = "0.016", .range = "> 0",
       .meaning = "rotor drag c"},
      {.key = "time_constant_s", .type = "number", .unit = "s", .default_text = "0.02", .range = ">= 0",
       .meaning = "first-order thrust lag (0: none)"},
      {.key = "min_thrust_n", .type = "number", .unit = "N", .default_text = "0", .range = ">= 0",
       .meaning = "per rotor"},
      {.key = "max_thrust_n", .type = "number", .unit = "N", .default_text = "9",
       .range = "> `min_thrust_n`, and 4 x >= m g", .meaning = "per rotor"},
      {.key = "thrust_scale", .type = "number", .default_text = "1", .range = "> 0",
       .meaning = "true thrust = scale x command + offset (the paper's force-to-thrust error)"},
      {.key = "thrust_offset_n", .type = "number", .unit = "N", .default_text = "0", .range = "finite",
       .meaning = "offset of the true thrust mapping"},
      {.key = "thrust_curve", .type = "[3]", .default_text = "[0, 1, 0] (linear)",
       .range = "finite; k0 >= 0, k1 >= 0, k1 + 2 k2 >= 0, k0 + k1 + k2 > 0",
       .meaning = "[k0, k1, k2]: true thrust = scale x `max_thrust_n` (k0 + k1 x + k2 x²) + offset, x = command / "
                  "`max_thrust_n` (clamped to [0, 1] when k2 != 0); Gazebo's motor: k = [s0², 2 s0 (1-s0), (1-s0)²], "
                  "PX4's THR_MDL_FAC a: [0, 1-a, a]"},
      {.key = "lag", .type = "enum", .default_text = "`thrust`",
       .meaning = "what the first-order lag acts on: the thrust, or the rotor speed (thrust = k_f speed², Gazebo)",
       .values = {"thrust", "speed"}},
      {.key = "time_constant_up_s", .type = "number", .unit = "s", .default_text = "`time_constant_s`",
       .range = ">= 0", .meaning = "lag while spinning up (target above the state); Gazebo: 0.0125"},
      {.key = "time_constant_down_s", .type = "number", .unit = "s", .default_text = "`time_constant_s`",
       .range = ">= 0", .meaning = "lag while spinning down; Gazebo: 0.025"},
  }};
  return b;
}

const Block& RotorListEntry() {
  static const Block b{"vehicles[i].rotors.list[j]", {
      {.key = "position_m", .type = "[3]", .unit = "m", .default_text = "**required**",
       .range = "finite; no two rotors within 1 cm; the body origin (centre of mass) inside the rotors",
       .meaning = "p_j, body frame FLU (x forward, y left, z up; z does not change the torque)"},
      {.key = "spin", .type = "enum", .default_text = "**required**",
       .range = "not all the same way (yaw must be independent of roll, pitch and thrust)",
       .meaning = "seen from above; the reaction torque of a `cw` rotor turns the body counter-clockwise (+z)",
       .values = {"cw", "ccw"}},
      {.key = "yaw_moment_per_thrust_m", .type = "number", .unit = "N m / N",
       .default_text = "`rotors.yaw_moment_per_thrust_m`", .range = "finite",
       .meaning = "c_j, this rotor's yaw reaction per N of thrust (PX4's |CA_ROTOR{j}_KM|; `spin` gives the sign): "
                  "physics, the mixer's allocation, the MPC's and PID's torque bounds",
       .bounds = Bounds::Positive()},
      {.key = "max_thrust_n", .type = "number", .unit = "N", .default_text = "`rotors.max_thrust_n`",
       .range = "finite, > `rotors.min_thrust_n`, >= this rotor's share of m g at hover",
       .meaning = "this rotor's upper thrust limit: physics (its clamp and thrust curve), the mixer's limits, "
                  "the MPC's and PID's largest thrust",
       .bounds = Bounds::Positive()},
  }};
  return b;
}

const Block& Camera() {
  static const Block b{"vehicles[i].camera", Concat(IntrinsicFields(), {
      {.key = "mount", .type = "map", .default_text = "forward-looking at the body origin",
       .meaning = "where the camera sits on the body, see `vehicles[i].camera.mount`"},
      {.key = "rate_hz", .type = "number", .unit = "Hz", .default_text = "`control_rate_hz`",
       .range = "the frame period must be a whole number of control periods", .meaning = "frame rate"},
      {.key = "latency_ms", .type = "number", .unit = "ms", .default_text = "0",
       .range = "a whole number of control periods", .meaning = "capture-to-delivery delay",
       .bounds = Bounds::NonNegative()},
      {.key = "pixel_noise_px", .type = "number", .unit = "px", .default_text = "0", .range = ">= 0",
       .meaning = "sigma per image axis"},
      {.key = "disparity_noise_px", .type = "number", .unit = "px", .default_text = "0", .range = ">= 0",
       .meaning = "stereo disparity sigma; depth sigma = Z² sigma / (fx b)"},
      {.key = "baseline_m", .type = "number", .unit = "m", .default_text = "0.12", .range = "> 0",
       .meaning = "stereo baseline"},
      {.key = "dropout_probability", .type = "number", .default_text = "0", .range = "[0, 1]",
       .meaning = "per feature per frame"},
      {.key = "min_depth_m", .type = "number", .unit = "m", .default_text = "0.001", .range = "> 0",
       .meaning = "nearer (or behind) is lost"},
      {.key = "render", .type = "map", .default_text = "absent (point camera)",
       .range = "a `square` target; `pixel_noise_px: 0`",
       .meaning = "the rendered marker camera, see `vehicles[i].camera.render` and docs/rendered_camera.md"},
  })};
  return b;
}

const Block& Render() {
  static const Block b{"vehicles[i].camera.render", {
      {.key = "marker", .type = "map", .default_text = "aruco_4x4_50 id 0",
       .meaning = "the printed marker, see `vehicles[i].camera.render.marker`"},
      {.key = "detector", .type = "map", .default_text = "cv::aruco's defaults, SUBPIX",
       .meaning = "detector parameters, see `vehicles[i].camera.render.detector`"},
      {.key = "supersampling", .type = "integer", .default_text = "16", .range = "[1, 256]",
       .meaning = "samples per edge pixel (N-rooks pattern)"},
      {.key = "blur_samples", .type = "integer", .default_text = "1", .range = "[1, 64]",
       .meaning = "sub-frame poses over the exposure (1: no motion blur)"},
      {.key = "roi", .type = "bool", .default_text = "true",
       .meaning = "render and search the marker's region first, the full frame when it is not found"},
      {.key = "roi_margin_px", .type = "integer", .unit = "px", .default_text = "24", .range = ">= 0",
       .meaning = "around the projected sheet"},
      {.key = "background_level", .type = "number", .default_text = "0.5", .range = "[0, 1]",
       .meaning = "reflectance of the background"},
      {.key = "white_level", .type = "number", .default_text = "0.9", .range = "[0, 1]", .meaning = "paper"},
      {.key = "black_level", .type = "number", .default_text = "0.05", .range = "[0, 1]", .meaning = "ink"},
      {.key = "vignetting", .type = "number", .default_text = "0", .range = "[0, 1)",
       .meaning = "relative loss at the image corner"},
      {.key = "exposure_ms", .type = "number", .unit = "ms", .default_text = "5", .range = "> 0",
       .meaning = "exposure, also the motion-blur window"},
      {.key = "electrons_per_ms", .type = "number", .unit = "e/ms", .default_text = "2000", .range = "> 0",
       .meaning = "for reflectance 1 at the image centre"},
      {.key = "gain_dn_per_e", .type = "number", .unit = "DN/e", .default_text = "0.02", .range = "> 0",
       .meaning = "sensor gain"},
      {.key = "gamma", .type = "number", .default_text = "1", .range = "> 0", .meaning = "output gamma (1: linear)"},
      {.key = "read_noise_e", .type = "number", .unit = "e", .default_text = "0", .range = ">= 0",
       .meaning = "read noise sigma"},
      {.key = "shot_noise", .type = "bool", .default_text = "false", .meaning = "Poisson shot noise"},
  }};
  return b;
}

const Block& RenderMarker() {
  static const Block b{"vehicles[i].camera.render.marker", {
      {.key = "family", .type = "enum", .default_text = "aruco_4x4_50",
       .meaning = "marker dictionary (AprilTag through cv::aruco's dictionary)",
       .values = {"aruco_4x4_50", "aruco_6x6_250", "apriltag_36h11"}},
      {.key = "id", .type = "integer", .default_text = "0", .range = "an id of the family", .meaning = "marker id"},
      {.key = "size_m", .type = "number", .unit = "m", .default_text = "the target's `side_m`",
       .range = "= the target's `side_m`", .meaning = "side of the black outer border"},
      {.key = "border_bits", .type = "integer", .default_text = "1", .range = ">= 1",
       .meaning = "black border width in cells"},
      {.key = "quiet_zone_m", .type = "number", .unit = "m", .default_text = "0.05", .range = ">= 0",
       .meaning = "white margin around the marker (below about 0.14 x size_m it is never detected)"},
  }};
  return b;
}

const Block& RenderDetector() {
  static const Block b{"vehicles[i].camera.render.detector", {
      {.key = "corner_refinement", .type = "enum", .default_text = "subpix",
       .meaning = "cv::aruco CORNER_REFINE_*, or lines: subpix, then each side fitted as a line and the sides intersected",
       .values = {"subpix", "contour", "apriltag", "none", "lines"}},
      {.key = "adaptive_thresh_win_size_min", .type = "integer", .unit = "px", .default_text = "3", .range = ">= 3",
       .meaning = "cv::aruco::DetectorParameters, same name"},
      {.key = "adaptive_thresh_win_size_max", .type = "integer", .unit = "px", .default_text = "23",
       .range = ">= the min", .meaning = "same"},
      {.key = "adaptive_thresh_win_size_step", .type = "integer", .unit = "px", .default_text = "10", .range = "> 0",
       .meaning = "same"},
      {.key = "adaptive_thresh_constant", .type = "number", .default_text = "7", .meaning = "same"},
      {.key = "min_marker_perimeter_rate", .type = "number", .default_text = "0.03", .range = "> 0",
       .meaning = "same"},
      {.key = "max_marker_perimeter_rate", .type = "number", .default_text = "4", .range = "> the min",
       .meaning = "same"},
      {.key = "polygonal_approx_accuracy_rate", .type = "number", .default_text = "0.03", .range = "> 0",
       .meaning = "same"},
      {.key = "min_marker_distance_rate", .type = "number", .default_text = "0.05", .range = ">= 0",
       .meaning = "same (candidates closer are merged)"},
      {.key = "corner_refinement_win_size", .type = "integer", .unit = "px", .default_text = "5", .range = ">= 1",
       .meaning = "same"},
      {.key = "corner_refinement_max_iterations", .type = "integer", .default_text = "30", .range = ">= 1",
       .meaning = "same"},
      {.key = "corner_refinement_min_accuracy", .type = "number", .unit = "px", .default_text = "0.01",
       .range = "> 0", .meaning = "same"},
      {.key = "use_aruco3_detection", .type = "bool", .default_text = "false",
       .meaning = "same: search candidates in a downscaled image (faster; see docs/rendered_camera.md)"},
      {.key = "min_side_length_canonical_img", .type = "integer", .unit = "px", .default_text = "32",
       .range = "[1, 4096]", .meaning = "same (aruco3: the smallest marker's side in the downscaled image)"},
      {.key = "min_marker_length_ratio_original_img", .type = "number", .default_text = "0", .range = "[0, 1]",
       .meaning = "same (aruco3: the smallest marker's side / the image's longer side)"},
  }};
  return b;
}

const Block& Mount() {
  static const Block b{"vehicles[i].camera.mount", {
      {.key = "rpy_deg", .type = "[3]", .unit = "deg", .default_text = "[0, 0, 0]",
       .meaning = "rotation of the camera relative to the forward-looking default: R_BC = Rz(yaw) Ry(pitch) Rx(roll) "
                  "· R_BC,forward, angles about the **body** axes; positive pitch tilts the optical axis **down**, "
                  "positive yaw turns it left",
       .bounds = Bounds::Closed(-180.0, 180.0)},
      {.key = "position_m", .type = "[3]", .unit = "m", .default_text = "[0, 0, 0]", .range = "finite",
       .meaning = "camera centre p_BC in the body frame"},
  }};
  return b;
}

const Block& EstimateNoise() {
  static const Block b{"vehicles[i].estimate_noise", {
      {.key = "velocity_mps", .type = "number", .unit = "m/s", .default_text = "0", .range = ">= 0",
       .meaning = "sigma per axis"},
      {.key = "attitude_deg", .type = "number", .unit = "deg", .default_text = "0", .range = ">= 0",
       .meaning = "sigma of the body-frame rotation error per axis"},
      {.key = "body_rates_dps", .type = "number", .unit = "deg/s", .default_text = "0", .range = ">= 0",
       .meaning = "sigma per axis"},
      {.key = "specific_force_mps2", .type = "number", .unit = "m/s²", .default_text = "0", .range = ">= 0",
       .meaning = "sigma per axis"},
  }};
  return b;
}

const Block& Replicate() {
  static const Block b{"vehicles[i].replicate", {
      {.key = "count", .type = "[3] integers", .default_text = "**required**",
       .range = "each in [1, 1000], product <= 10000", .meaning = "instances along world x, y, z"},
      {.key = "spacing_m", .type = "[3]", .unit = "m", .default_text = "**required**", .range = "> 0 where count > 1",
       .meaning = "offset between neighbours along world x, y, z"},
  }};
  return b;
}

// ------------------------------------------------------------ controller

const Block& Controller() {
  static const Block b{"vehicles[i].controller", {
      {.key = "type", .type = "string", .default_text = "`ibvs_mpc`",
       .range = "a registered type or `remote`",
       .meaning = "the built-ins `ibvs_mpc` (the paper's scheme), `ibvs_pid` (IBVS velocity tracked by a cascaded "
                  "PID) and `ibvs_mpc_offset_free` (the paper's MPC with a disturbance estimate); a plugin's type "
                  "(`--plugin LIB.so`, `servobench-server --plugin-dir`); or `remote`, a controller driven by a "
                  "client over the protocol ([docs/controllers.md](../docs/controllers.md))"},
      {.key = "params", .type = "map", .default_text = "none",
       .meaning = "the controller type's own parameters, checked by the type (a plugin's); built-ins and `remote` "
                  "take none"},
      {.key = "command", .type = "enum", .default_text = "**required** for `remote`",
       .range = "`wrench`, `rotor_thrusts`, `attitude_thrust`, `velocity`",
       .meaning = "what the remote client commands; only for `remote` (other types declare their level)"},
      {.key = "inner_loop", .type = "enum", .default_text = "`mpc`",
       .meaning = "what tracks a `velocity` command (the `mpc` or `pid` section configures it); only for plugin and "
                  "remote types",
       .values = {"mpc", "pid"}},
      {.key = "ibvs", .type = "map", .default_text = "see `controller.ibvs`", .meaning = "the IBVS law, Eq. (4)"},
      {.key = "reference", .type = "map", .default_text = "see `controller.reference`",
       .meaning = "the MPC reference x*, Eq. (18)-(19); `reference.max_speed_mps` also bounds a `velocity` command "
                  "(30 m/s when unset)"},
      {.key = "mpc", .type = "map", .default_text = "see `controller.mpc`",
       .meaning = "the MPC, Eq. (28); `ibvs_mpc` and `ibvs_mpc_offset_free`, and the `velocity` inner loop"},
      {.key = "pid", .type = "map", .default_text = "see `controller.pid`",
       .meaning = "the cascaded PID; `ibvs_pid`, the `velocity` inner loop with `inner_loop: pid`, and the attitude "
                  "and rate loops that close an `attitude_thrust` command (its tilt limit, thrust range and max rate "
                  "also clip that command)"},
      {.key = "offset_free", .type = "map", .default_text = "see `controller.offset_free`",
       .meaning = "the disturbance observer; `ibvs_mpc_offset_free` only"},
      {.key = "excitation", .type = "map", .default_text = "absent (none)",
       .meaning = "a multisine added to the commanded wrench, for identification flights"},
      {.key = "model", .type = "map or file name", .default_text = "the truth",
       .meaning = "what the controller believes, see `controller.model`"},
  }};
  return b;
}

const Block& Ibvs() {
  static const Block b{"vehicles[i].controller.ibvs", {
      {.key = "gain", .type = "number", .unit = "1/s", .default_text = "0.5", .range = "> 0",
       .meaning = "eta (constant gain)"},
      {.key = "adaptive_gain", .type = "map", .default_text = "absent",
       .meaning = "present = adaptive gain on (ViSP's), see `controller.ibvs.adaptive_gain`"},
      {.key = "depth", .type = "enum", .default_text = "`current`", .meaning = "depth in L_s",
       .values = {"current", "desired", "mean"}},
      {.key = "min_features", .type = "integer", .default_text = "4", .range = "[3, number of target points]",
       .meaning = "fewer usable points = feature loss"},
      {.key = "max_features", .type = "integer", .default_text = "16",
       .range = ">= `min_features` and >= number of target points (upper bound: `IbvsOptions::Validate`)",
       .meaning = "workspace capacity"},
  }};
  return b;
}

const Block& AdaptiveGain() {
  static const Block b{"vehicles[i].controller.ibvs.adaptive_gain", {
      {.key = "at_zero", .type = "number", .unit = "1/s", .default_text = "1.0", .range = "> `at_infinity`",
       .meaning = "eta at zero error"},
      {.key = "at_infinity", .type = "number", .unit = "1/s", .default_text = "0.3", .range = "> 0",
       .meaning = "eta for large errors"},
      {.key = "slope_at_zero", .type = "number", .default_text = "30", .range = "> 0", .meaning = "-eta'(0)"},
  }};
  return b;
}

const Block& Reference() {
  static const Block b{"vehicles[i].controller.reference", {
      {.key = "lever_arm", .type = "bool", .default_text = "false",
       .meaning = "include omega x p_BC (the paper ignores it)"},
      {.key = "body_rates", .type = "enum", .default_text = "`zero`",
       .meaning = "`paper` is Eq. (19); zero rates are consistent with the zero attitude of (18), see "
                  "[docs/architecture.md](../docs/architecture.md#reference-attitude-and-body-rates)",
       .values = {"zero", "paper"}},
      {.key = "max_speed_mps", .type = "number", .unit = "m/s", .default_text = "0", .range = ">= 0",
       .meaning = "limit of the reference speed; 0 = no limit"},
  }};
  return b;
}

const Block& Mpc() {
  static const Block b{"vehicles[i].controller.mpc", {
      {.key = "horizon", .type = "integer", .unit = "steps", .default_text = "10", .range = "[1, 1000]", .meaning = "N"},
      {.key = "q_x", .type = "[9]", .default_text = "[100, 100, 100, 1, 1, 1, 1, 1, 1]", .range = "each > 0",
       .meaning = "diag Q_x over [v_W, roll/pitch/yaw, body rates] (the paper: eigenvalues in [1, 100])"},
      {.key = "q_u", .type = "[4]", .default_text = "[2, 2, 2, 1]", .range = "each > 0",
       .meaning = "diag Q_u over [tau_x, tau_y, tau_z, nu_z] (the paper: [1, 2])"},
      {.key = "tilt_limit_deg", .type = "number", .unit = "deg", .default_text = "20 (pi/9)",
       .range = "(0, 85.9) (1.5 rad)", .meaning = "|roll|, |pitch|"},
      {.key = "yaw_limit_deg", .type = "number", .unit = "deg", .default_text = "20", .range = "> 0",
       .meaning = "|yaw - held yaw|"},
      {.key = "min_thrust_n", .type = "number", .unit = "N", .default_text = "4 x believed `min_thrust_n`",
       .range = ">= 0, < believed m g", .meaning = "nu_min"},
      {.key = "max_thrust_to_weight", .type = "number",
       .default_text = "min(4, 4 x believed `max_thrust_n` / (believed m g))", .range = "> 1",
       .meaning = "nu_max = this x m g; the default never asks for more than the believed rotors give"},
      {.key = "arm_length_m", .type = "number", .unit = "m", .default_text = "believed `rotors.arm_length_m`",
       .range = "> 0",
       .meaning = "a_l in |tau_xy| <= nu_z a_l / 4. Not given with a believed `rotors.list`: per-axis bounds "
                  "|tau_x| <= k_x nu_z, |tau_y| <= k_y nu_z from the geometry (docs/architecture.md, rotor geometry)"},
      {.key = "yaw_torque_limit_nm", .type = "number", .unit = "N m", .default_text = "0.2", .range = "> 0",
       .meaning = "|tau_z| (not in the paper)"},
      {.key = "terminal", .type = "enum", .default_text = "`riccati`",
       .meaning = "terminal cost Q_f only; the paper's x_N = x*_N (29); or Q_f + L1 penalty",
       .values = {"riccati", "equality", "soft"}},
      {.key = "soft_terminal_weight", .type = "number", .default_text = "1e4", .range = "> 0",
       .meaning = "rho of `soft`"},
      {.key = "max_iterations", .type = "integer", .default_text = "2000", .range = ">= 1",
       .meaning = "active-set changes per solve"},
      {.key = "feasibility_tolerance", .type = "number", .default_text = "1e-9", .range = "(0, 1e-3)",
       .meaning = "of the active-set QP solver"},
      {.key = "warm_start", .type = "bool", .default_text = "true",
       .meaning = "start each solve from the last active set"},
      {.key = "fallback", .type = "enum", .default_text = "`terminal_cost`",
       .meaning = "what happens when a solve is not `solved`: re-solve with the `riccati` terminal "
                  "(`terminal_cost`), or apply the next input of the last solved plan open loop (`shifted_plan`); "
                  "when that is not possible either, the saturated LQR of the same weights (always defined, closed "
                  "loop). Every such tick counts in `solver.fallbacks`",
       .values = {"terminal_cost", "shifted_plan"}},
  }};
  return b;
}

const Block& Pid() {
  constexpr std::string_view kBelief = "from the belief, as for `mpc`";
  static const Block b{"vehicles[i].controller.pid", {
      {.key = "velocity_kp", .type = "[3]", .unit = "1/s", .default_text = "[4, 4, 6]",
       .meaning = "velocity loop, proportional"},
      {.key = "velocity_ki", .type = "[3]", .unit = "1/s²", .default_text = "[3, 3, 9]",
       .meaning = "velocity loop, integral"},
      {.key = "velocity_integral_limit_mps2", .type = "number", .unit = "m/s²", .default_text = "2",
       .meaning = "anti-windup bound of the velocity integral"},
      {.key = "integral_on_model_error", .type = "bool", .default_text = "true",
       .meaning = "integrate the error of a lagged model of the velocity response, not the raw error"},
      {.key = "model_lag_s", .type = "[3]", .unit = "s", .default_text = "[0.07, 0.07, 0.01]",
       .meaning = "lag of that model per axis"},
      {.key = "attitude_kp", .type = "[3]", .unit = "1/s", .default_text = "[12, 12, 3]",
       .meaning = "attitude loop, proportional"},
      {.key = "rate_kp", .type = "[3]", .unit = "1/s", .default_text = "[25, 25, 10]",
       .meaning = "rate loop, proportional"},
      {.key = "rate_ki", .type = "[3]", .unit = "1/s²", .default_text = "[0, 0, 0]", .meaning = "rate loop, integral"},
      {.key = "rate_kd", .type = "[3]", .default_text = "[0, 0, 0]", .meaning = "rate loop, derivative"},
      {.key = "rate_integral_limit_dps2", .type = "number", .unit = "deg/s²", .default_text = "286.5 (5 rad/s²)",
       .meaning = "anti-windup bound of the rate integral"},
      {.key = "gyroscopic_compensation", .type = "bool", .default_text = "true",
       .meaning = "add omega x M omega to the torque"},
      {.key = "max_rate_dps", .type = "number", .unit = "deg/s", .default_text = "171.9 (3 rad/s)",
       .meaning = "body-rate setpoint limit"},
      {.key = "tilt_limit_deg", .type = "number", .unit = "deg", .default_text = "20", .range = "(0, 85.9) (1.5 rad)",
       .meaning = "|roll|, |pitch| setpoint limit"},
      {.key = "min_thrust_n", .type = "number", .unit = "N", .default_text = kBelief, .meaning = "thrust range"},
      {.key = "max_thrust_to_weight", .type = "number", .default_text = kBelief, .meaning = "thrust range"},
      {.key = "arm_length_m", .type = "number", .unit = "m", .default_text = kBelief,
       .meaning = "roll/pitch torque limit (per axis from a believed `rotors.list` when not given)"},
      {.key = "yaw_torque_limit_nm", .type = "number", .unit = "N m", .default_text = "0.2",
       .meaning = "|tau_z|"},
  }};
  return b;
}

const Block& OffsetFree() {
  static const Block b{"vehicles[i].controller.offset_free", {
      {.key = "observer_time_constant_s", .type = "number", .unit = "s", .default_text = "0.3", .range = "[2 h, 100]",
       .meaning = "T: both observer poles at exp(-h / T) (l_1 = 1 - p^2, l_2 = (1 - p)^2 / h); smaller reacts faster "
                  "and passes more velocity noise into the thrust"},
      {.key = "max_disturbance_mps2", .type = "number", .unit = "m/s²", .default_text = "3", .range = "(0, 20]",
       .meaning = "clamp of the estimate per axis (anti-windup, e.g. on the ground)"},
  }};
  return b;
}

const Block& Excitation() {
  static const Block b{"vehicles[i].controller.excitation", {
      {.key = "torque_rms_nm", .type = "[3]", .unit = "N m", .default_text = "[0, 0, 0]", .range = "each in [0, 1]",
       .meaning = "RMS of the multisine on each torque"},
      {.key = "thrust_rms_n", .type = "number", .unit = "N", .default_text = "0", .range = "[0, 20]",
       .meaning = "RMS of the multisine on the total thrust"},
      {.key = "min_frequency_hz", .type = "number", .unit = "Hz", .default_text = "0.2", .range = "> 0",
       .meaning = "lowest sine"},
      {.key = "max_frequency_hz", .type = "number", .unit = "Hz", .default_text = "8",
       .range = "(`min_frequency_hz`, control rate / 4]", .meaning = "highest sine"},
      {.key = "components", .type = "integer", .default_text = "6", .range = "[1, 64]", .meaning = "sines per channel"},
      {.key = "start_s", .type = "number", .unit = "s", .default_text = "0", .range = "0 <= start < end",
       .meaning = "when the excitation starts"},
      {.key = "end_s", .type = "number", .unit = "s", .default_text = "the end of the run",
       .meaning = "when it ends"},
      {.key = "ramp_s", .type = "number", .unit = "s", .default_text = "1", .range = ">= 0, <= (end - start) / 2",
       .meaning = "fade in and out"},
  }};
  return b;
}

// ------------------------------------------------------- believed model

const Block& Model() {
  static const Block b{"vehicles[i].controller.model", {
      {.key = "description", .type = "string", .default_text = "\"\"",
       .meaning = "provenance (e.g. \"identified from flight 3\")"},
      {.key = "mass_kg", .type = "number", .unit = "kg", .default_text = "`body.mass_kg`", .range = "> 0",
       .meaning = "MPC model, hover thrust"},
      {.key = "inertia_kgm2", .type = "[3]", .unit = "kg m²", .default_text = "`body.inertia_kgm2`",
       .range = "each > 0 (no triangle check)", .meaning = "MPC model"},
      {.key = "rotors", .type = "map", .default_text = "the true rotors",
       .meaning = "the believed rotors, see `controller.model.rotors`"},
      {.key = "camera", .type = "map", .default_text = "the true camera",
       .meaning = "the believed camera, see `controller.model.camera`"},
      {.key = "identification", .type = "map", .default_text = "none",
       .meaning = "provenance written by `servobench identify`; must be a map, otherwise ignored"},
  }};
  return b;
}

const Block& ModelRotors() {
  static const Block b{"vehicles[i].controller.model.rotors", {
      {.key = "layout", .type = "enum", .default_text = "the true rotors",
       .meaning = "the mixer (wrench -> rotor commands); not with `list`", .values = {"x", "plus"}},
      {.key = "list", .type = "list", .default_text = "the true rotors", .range = "4 rotors",
       .meaning = "the believed explicit geometry (the keys of `rotors.list[j]`): the mixer and the MPC's and "
                  "PID's torque bounds"},
      {.key = "arm_length_m", .type = "number", .unit = "m", .default_text = "the true rotors", .range = "> 0",
       .meaning = "the mixer and the MPC's a_l"},
      {.key = "yaw_moment_per_thrust_m", .type = "number", .unit = "N m / N", .default_text = "the true rotors",
       .range = "> 0", .meaning = "the mixer"},
      {.key = "min_thrust_n", .type = "number", .unit = "N", .default_text = "the true rotors", .range = ">= 0",
       .meaning = "mixer limits, MPC thrust limits"},
      {.key = "max_thrust_n", .type = "number", .unit = "N", .default_text = "the true rotors",
       .range = "4 x max must hover the believed mass", .meaning = "mixer limits, MPC thrust limits"},
      {.key = "thrust_scale", .type = "number", .default_text = "**1 (not the truth)**", .range = "(0.2, 5]",
       .meaning = "the believed thrust mapping thrust = scale x command + offset, inverted by the flight-control "
                  "layer"},
      {.key = "thrust_offset_n", .type = "number", .unit = "N", .default_text = "**0 (not the truth)**",
       .range = "|offset| < `max_thrust_n`", .meaning = "offset of the believed thrust mapping"},
      {.key = "time_constant_s", .type = "number", .unit = "s", .default_text = "none",
       .meaning = "the believed rotor lag, recorded (the MPC model (6) has no rotor lag, so no controller uses it "
                  "yet)",
       .bounds = Bounds::Closed(0.0, 1.0)},
      {.key = "lag_compensation", .type = "map", .default_text = "none (off)",
       .meaning = "correct every wrench for the mean thrust an asymmetric rotor lag adds to a dithering command, "
                  "predicted from the vehicle's own commands, see `controller.model.rotors.lag_compensation`"},
  }};
  return b;
}

const Block& ModelLagCompensation() {
  static const Block b{"vehicles[i].controller.model.rotors.lag_compensation", {
      {.key = "time_constant_up_s", .type = "number", .unit = "s", .default_text = "0.0125",
       .meaning = "the speed lag's spin-up time constant (`identify --motor-lag speed`: T_up)",
       .bounds = Bounds{0.0, 1.0, true, false}},
      {.key = "time_constant_down_s", .type = "number", .unit = "s", .default_text = "0.025",
       .meaning = "the spin-down time constant (T_down)", .bounds = Bounds{0.0, 1.0, true, false}},
      {.key = "thrust_quad_n_per_n2", .type = "number", .unit = "N / N²", .default_text = "0",
       .meaning = "curvature q of the target thrust in the command: thrust = scale u + offset + q (u - u_c)²",
       .bounds = Bounds::Closed(-10.0, 10.0)},
      {.key = "command_center_n", .type = "number", .unit = "N", .default_text = "0",
       .meaning = "u_c, the command where the believed linear map is the curve's tangent (the identified u0)",
       .bounds = Bounds::Closed(0.0, 1000.0)},
      {.key = "averaging_time_s", .type = "number", .unit = "s", .default_text = "1",
       .meaning = "time constant of the running average of the predicted bias",
       .bounds = Bounds{0.0, 100.0, true, false}},
  }};
  return b;
}

const Block& ModelCamera() {
  static const Block b{"vehicles[i].controller.model.camera", Concat(IntrinsicFields(), {
      {.key = "mount", .type = "map", .default_text = "the true mount",
       .meaning = "R_BC, p_BC of the reference x* (the keys of `vehicles[i].camera.mount`)"},
  })};
  return b;
}

// ----------------------------------------------------------- Monte Carlo

const Block& MonteCarlo() {
  static const Block b{"montecarlo", {
      {.key = "design", .type = "enum", .default_text = "`random`",
       .meaning = "independent draws, or the Saltelli design for Sobol' indices",
       .values = {"random", "sobol_saltelli"}},
      {.key = "base_samples", .type = "integer", .default_text = "64", .range = "[2, 1e8 / (k + 2)]",
       .meaning = "`sobol_saltelli` only: N base samples, N (k + 2) trials for k sampled fields (`*` expanded); a "
                  "power of two keeps the Sobol' points balanced"},
      {.key = "trials", .type = "integer", .default_text = "100", .range = "[1, 1e8]",
       .meaning = "number of trials (`random` only: `sobol_saltelli` derives it from `base_samples`)"},
      {.key = "base_seed", .type = "integer", .default_text = "the top-level `seed` (else 1)",
       .range = "[0, 2^64 - 1]",
       .meaning = "`random`: trial i uses seed `base_seed + i`; `sobol_saltelli`: the noise seed of a trial of base "
                  "sample s is `base_seed + 2 s` (+ 1 in matrix B), and `base_seed` also scrambles the Sobol' points"},
      {.key = "success_px", .type = "number", .default_text = "`metrics.converged_px` (else 2)", .range = "> 0",
       .meaning = "a trial succeeds when every segment of every vehicle is `converged`; written into every trial as "
                  "`metrics.converged_px`"},
      {.key = "parameters", .type = "list", .default_text = "none",
       .meaning = "randomized fields, see `montecarlo.parameters[i]`"},
  }};
  return b;
}

const Block& McParameter() {
  static const Block b{"montecarlo.parameters[i]", {
      {.key = "path", .type = "string", .default_text = "**required**",
       .meaning = "the field, spelled as the loader's errors spell it: `vehicles[0].body.mass_kg`, "
                  "`vehicles[0].initial.position_m[1]`, `vehicles[*].rotors.thrust_scale`. `[*]` = every element of "
                  "the list, each drawn independently (`vehicles[*].body.inertia_kgm2[*]`: every axis of every "
                  "vehicle). Quote it inside a flow map (`{path: \"vehicles[0].body.mass_kg\", ...}`): `[` is a flow "
                  "indicator"},
      {.key = "distribution", .type = "enum", .default_text = "**required**", .range = "`uniform`, `normal`, `lognormal`",
       .meaning = "how d is drawn"},
      {.key = "relative", .type = "bool", .default_text = "false (`lognormal`: always true)",
       .meaning = "`uniform`, `normal`: false = value = nominal + d (d in the field's unit), true = value = nominal · "
                  "(1 + d) (d a fraction)"},
      {.key = "low", .type = "number", .default_text = "**required** for `uniform`", .range = "<= `high`",
       .meaning = "d ~ U[low, high]"},
      {.key = "high", .type = "number", .default_text = "**required** for `uniform`", .range = ">= `low`",
       .meaning = "d ~ U[low, high]"},
      {.key = "mean", .type = "number", .default_text = "0", .meaning = "`normal`: d ~ N(mean, sigma²)"},
      {.key = "sigma", .type = "number", .default_text = "**required** for `normal`, `lognormal`", .range = ">= 0",
       .meaning = "`normal`: d ~ N(mean, sigma²); `lognormal`: value = nominal · exp(N(mu, sigma²))"},
      {.key = "mu", .type = "number", .default_text = "0",
       .meaning = "`lognormal`: always multiplicative, median nominal · e^mu"},
      {.key = "min", .type = "number", .default_text = "none", .range = "<= `max`", .meaning = "clamp after drawing"},
      {.key = "max", .type = "number", .default_text = "none", .range = ">= `min`", .meaning = "clamp after drawing"},
      {.key = "step", .type = "number", .default_text = "none", .range = "> 0",
       .meaning = "then round to a multiple of `step`: integer fields (`step: 1`), `camera.latency_ms` (a whole number "
                  "of control periods, `step: 10` at 100 Hz)"},
  }};
  return b;
}

const Block& Variant() {
  static const Block b{"variants[i]", {
      {.key = "name", .type = "string", .default_text = "**required**", .range = "unique, `[A-Za-z0-9_.-]+`",
       .meaning = "name in reports"},
      {.key = "description", .type = "string", .default_text = "\"\"", .meaning = "free text"},
      {.key = "vehicles", .type = "list of indices", .default_text = "every vehicle",
       .range = "indices into `vehicles`, no duplicates", .meaning = "the `vehicles` entries it applies to"},
      {.key = "controller", .type = "map", .default_text = "the scenario as written",
       .meaning = "merged into `vehicles[j].controller`: map keys replaced recursively, anything else (scalars, "
                  "lists) replaced whole"},
  }};
  return b;
}

const std::vector<const Block*>& SchemaBlocks() {
  static const std::vector<const Block*> blocks = {
      &ScenarioRoot(), &World(),        &Metrics(),     &TargetEntry(),   &MissionSegment(), &Goal(),
      &VehicleEntry(), &Initial(),      &Body(),        &Rotors(),        &RotorListEntry(), &Camera(),         &Mount(),
      &Render(),       &RenderMarker(), &RenderDetector(),
      &EstimateNoise(), &Controller(),  &Ibvs(),        &AdaptiveGain(),  &Reference(),      &Mpc(),
      &Pid(),          &OffsetFree(),   &Excitation(),  &Model(),         &ModelRotors(),    &ModelLagCompensation(), &ModelCamera(),
      &Replicate(),    &MonteCarlo(),   &McParameter(), &Variant()};
  return blocks;
}

// ----------------------------------------------------------------- suite

const Block& Suite() {
  static const Block b{"suite", {
      {.key = "name", .type = "string", .default_text = "file stem", .meaning = "name in the table"},
      {.key = "description", .type = "string", .default_text = "\"\"", .meaning = "free text"},
      {.key = "controllers", .type = "list", .default_text = "**required**", .range = ">= 1, unique labels",
       .meaning = "each a string `TYPE[:PARAMS]` or a map, see `suite.controllers[i]`"},
      {.key = "scenarios", .type = "list", .default_text = "**required**", .range = ">= 1",
       .meaning = "each a file name (relative to the suite file) or a map, see `suite.scenarios[i]`"},
  }};
  return b;
}

const Block& SuiteController() {
  static const Block b{"suite.controllers[i]", {
      {.key = "type", .type = "string", .default_text = "**required**",
       .meaning = "a controller type of the registry (`servobench controllers`)"},
      {.key = "params", .type = "map", .default_text = "none", .meaning = "the type's params; label `TYPE:{params}`"},
  }};
  return b;
}

const Block& SuiteScenario() {
  static const Block b{"suite.scenarios[i]", {
      {.key = "file", .type = "string", .default_text = "**required**", .meaning = "the scenario file"},
      {.key = "name", .type = "string", .default_text = "the scenario's `name`", .meaning = "the row label"},
      {.key = "trials", .type = "integer", .default_text = "the scenario's `montecarlo.trials`",
       .range = "[1, 10000000]", .meaning = "only for a Monte Carlo scenario: its number of trials"},
  }};
  return b;
}

const std::vector<const Block*>& SuiteBlocks() {
  static const std::vector<const Block*> blocks = {&Suite(), &SuiteController(), &SuiteScenario()};
  return blocks;
}

}  // namespace servobench::server::schema
