#pragma once
// The automatic pass with a rig, after its last frame: one label per physical marker where the
// neutral frame gave a marker two (internal).
//
// The neutral frame labels every front dot M.. and every mirror dot no front dot pairs with
// <view>-NN. When a front dot's pairing is left out there (two dots near one epipolar curve, a
// residual just past the tolerance), its mirror image becomes a mirror-only label and both
// labels are followed all take long: the sweep found this on 14 of 20 rigs. Over the whole
// take the head moves, the epipolar curves move with it, and only the right partner stays on
// the front track's curve frame after frame. A mirror-only label is merged into the front
// label whose rows reproject with it within `association.epipolar_tol_px` on every frame both
// are trusted (a third view, where the front label has one, must agree too) and whose point
// lies within `association.surface_tol_mm` of the face the other paired markers describe
// (surface_prior.h; on a still head a wrong partner can stay on the curve, but not on the
// face), on at least kMinFrames frames; when exactly one front label fits, no other
// mirror-only label fits that one, and it has no trusted row of its own in that mirror where
// the mirror-only label is trusted. A mirror-only label is trusted in one mirror and has no
// row with a position in any other view (a label whose front rows are all flagged is for a
// person to look at; merging would drop those rows). The merged rows keep their statuses; the 3D and path
// reviews that follow judge them like any other.
// Thread-safety: reentrant.

#include "mirrorcap/calib/rig.h"
#include "mirrorcap/tracking/tracker.h"
#include "mirrorcap/tracking/tracks.h"

namespace mirrorcap::internal {

struct StitchReport {
  int merged_labels = 0;  // mirror-only labels merged into a front label
  int moved_rows = 0;     // their rows now under the front label
};

StitchReport StitchMirrorOnlyLabels(const Rig& rig, const TrackerOptions& options,
                                    int from_frame, int to_frame, Tracks2D* tracks);

}  // namespace mirrorcap::internal
