// The field tables of a vehicle: its truth (body, rotors, camera, render,
// mount, estimate noise, replicate) and the controller's believed model of
// it (controller.model), which shares the camera's intrinsic fields. See
// schema_tables.cc for what the columns mean.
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
      {.key = "background", .type = "map", .default_text = "absent (uniform `background_level`)",
       .meaning = "a texture image printed on the target's plane around the sheet, see "
                  "`vehicles[i].camera.render.background`"},
      {.key = "supersampling", .type = "integer", .default_text = "16", .range = "[1, 256]",
       .meaning = "N-rooks samples per pixel on the textured wall (edge pixels get their exact area)"},
      {.key = "blur_samples", .type = "integer", .default_text = "1", .range = "[1, 64]",
       .meaning = "sub-frame poses over the exposure (1: no motion blur)"},
      {.key = "roi", .type = "bool", .default_text = "true",
       .meaning = "render and search the marker's region first, the full frame when it is not found"},
      {.key = "roi_margin_px", .type = "integer", .unit = "px", .default_text = "24", .range = ">= 0",
       .meaning = "around the projected sheet"},
      {.key = "background_level", .type = "number", .default_text = "0.5", .range = "[0, 1]",
       .meaning = "reflectance of the background (where a `background` texture is, the texture's)"},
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

const Block& RenderBackground() {
  static const Block b{"vehicles[i].camera.render.background", {
      {.key = "image", .type = "string", .default_text = "required",
       .range = "an image file OpenCV reads (PNG, JPEG, PGM, ...), relative to the scenario file",
       .meaning = "read once as grey; texel value / 255 is the reflectance"},
      {.key = "size_m", .type = "[2]", .unit = "m", .default_text = "required",
       .range = "> 0; without `tile`, at least the sheet (`size_m` + 2 `quiet_zone_m`) both ways",
       .meaning = "printed width (along the marker's rows) and height, centred on the target"},
      {.key = "tile", .type = "bool", .default_text = "false",
       .meaning = "repeat the image over the whole plane (`size_m` is one tile); else rays beyond it see "
                  "`background_level`"},
  }};
  return b;
}

const Block& RenderDetector() {
  static const Block b{"vehicles[i].camera.render.detector", {
      {.key = "corner_refinement", .type = "enum", .default_text = "subpix",
       .meaning = "cv::aruco CORNER_REFINE_*, or lines: subpix, then each side fitted as a line and the sides intersected",
       .values = {"subpix", "contour", "apriltag", "none", "lines"}},
      {.key = "adaptive_thresh_win_size_min", .type = "integer", .unit = "px", .default_text = "13", .range = ">= 3",
       .meaning = "cv::aruco::DetectorParameters, same name"},
      {.key = "adaptive_thresh_win_size_max", .type = "integer", .unit = "px", .default_text = "13",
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

}  // namespace servobench::server::schema
