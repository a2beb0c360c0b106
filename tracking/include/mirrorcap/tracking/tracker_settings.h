#pragma once
// The option tables of the tracking settings (common/option_table.h): every field of
// DetectorOptions, AssociationOptions and TrackerOptions defined once, with its unit, range
// and help. session.json's "settings" object, the Check() functions, `mirrorcap track --set`
// and `--list-settings` (and the GUI's settings form) all come from these.
// Thread-safety: the tables are built once, then immutable.

#include "mirrorcap/common/option_table.h"
#include "mirrorcap/tracking/tracker.h"

namespace mirrorcap {

const OptionTable<DetectorOptions>& DetectorSettings();
const OptionTable<AssociationOptions>& AssociationSettings();
// The detector's fields under "detector.", the association's under "association.".
const OptionTable<TrackerOptions>& TrackerSettings();

}  // namespace mirrorcap
