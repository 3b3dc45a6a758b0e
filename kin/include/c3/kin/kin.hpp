// Umbrella header for the Epson C3 kinematics library (c3::kin). See docs/kinematics.md.
#pragma once

#include "c3/kin/c3_model.hpp"
#include "c3/kin/cell.hpp"
#include "c3/kin/dls.hpp"
#include "c3/kin/fk.hpp"
#include "c3/kin/ik.hpp"
#include "c3/kin/jacobian.hpp"
#include "c3/kin/mapping.hpp"
#include "c3/kin/orientation.hpp"
#include "c3/kin/reach.hpp"
#include "c3/kin/selection.hpp"
#include "c3/kin/types.hpp"
#include "c3/kin/warnings.hpp"
