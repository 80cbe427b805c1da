// Internal to scenario/: the blocks of the schema (schema.h), one accessor
// each, for the readers. Each returns a function-local static, so a reader
// in another file never sees a block before it is built.
#pragma once

#include "servobench/server/scenario/schema.h"

namespace servobench::server::schema {

// Scenario (scenario.cc, vehicle_spec.cc, controller_spec.cc).
const Block& ScenarioRoot();
const Block& World();
const Block& Metrics();
const Block& TargetEntry();
const Block& MissionSegment();
const Block& Goal();
const Block& VehicleEntry();
const Block& Initial();
const Block& Body();
const Block& Rotors();
const Block& RotorListEntry();
const Block& Camera();
const Block& Mount();
const Block& Render();          // render_reader.cc
const Block& RenderMarker();
const Block& RenderBackground();
const Block& RenderDetector();
const Block& EstimateNoise();
const Block& Replicate();
// Controller (controller_spec.cc).
const Block& Controller();
const Block& Ibvs();
const Block& AdaptiveGain();
const Block& Reference();
const Block& Mpc();
const Block& Pid();
const Block& OffsetFree();
const Block& Excitation();
// Model files and controller.model (model_file.cc).
const Block& Model();
const Block& ModelRotors();
const Block& ModelLagCompensation();
const Block& ModelCamera();
// Monte Carlo (montecarlo.cc).
const Block& MonteCarlo();
const Block& McParameter();
const Block& Variant();
// Suite files (suite.cc).
const Block& Suite();
const Block& SuiteController();
const Block& SuiteScenario();

}  // namespace servobench::server::schema
