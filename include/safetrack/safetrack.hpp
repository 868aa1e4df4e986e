#pragma once
//! \file safetrack.hpp
//! Umbrella header: safety-critical, performance-guaranteed trajectory tracking for unicycle
//! robots (flexible performance funnels, auxiliary system, position-heading CBF, analytic filter).

#include "safetrack/types.hpp"
#include "safetrack/series_math.hpp"
#include "safetrack/enums.hpp"
#include "safetrack/unicycle.hpp"
#include "safetrack/tracking_errors.hpp"
#include "safetrack/performance_function.hpp"
#include "safetrack/flexible_bounds.hpp"
#include "safetrack/auxiliary_system.hpp"
#include "safetrack/guidance.hpp"
#include "safetrack/obstacle.hpp"
#include "safetrack/cbf.hpp"
#include "safetrack/filter.hpp"
#include "safetrack/cbf_joint.hpp"
#include "safetrack/joint_filter.hpp"
#include "safetrack/status.hpp"
#include "safetrack/params.hpp"
#include "safetrack/controller.hpp"
#include "safetrack/trajectory.hpp"
#include "safetrack/wheels.hpp"
#include "safetrack/sensing.hpp"
#include "safetrack/simulator.hpp"
#include "safetrack/run_metrics.hpp"
