// Events of a demonstration: the candidate skill boundaries the segmentation session
// starts from (docs/library.md).  Everything is read from the task's description — the
// command schema's gripper column, the predicates named *_grasped, the observation's
// point, quaternion and one-dimensional metric/radian fields, the other predicates — so
// the same code serves every task; no task is named here.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "appl/data/demos.h"
#include "appl/tasks/spec.h"

namespace appl::library {

enum class EventKind {
  kGripperClose,        ///< the gripper command turns to closing (> 0)
  kGripperOpen,         ///< the gripper command turns to opening (<= 0)
  kGraspOn,             ///< a *_grasped predicate turns true (subject: the object)
  kGraspOff,            ///< ... turns false
  kMotionOnset,         ///< a point field starts moving (subject: the field)
  kMotionOffset,        ///< ... comes to rest
  kRotationOnset,       ///< a quaternion field starts turning
  kRotationOffset,      ///< ... stops turning
  kArticulationOnset,   ///< a one-dimensional m/rad field starts changing (drawer, lid)
  kArticulationOffset,  ///< ... stops changing
  kPredicateOn,         ///< another predicate turns true (subject: the predicate)
  kPredicateOff,        ///< ... turns false
};
/// "gripper_close", "grasp_on", "motion_onset", ... (the names events.json stores).
std::string_view EventKindName(EventKind kind);

/// One event.  `step` is the control step whose row first shows the new state: for
/// predicates and the gripper command the row after that step's action, for motion the
/// first step of the debounced run.
struct Event {
  int step = 0;
  EventKind kind = EventKind::kPredicateOn;
  std::string subject;  ///< object, field or predicate name
  nlohmann::json ToJson() const;
};

/// Thresholds of the event extraction.  Motion is the finite-difference speed between
/// consecutive observations times the control rate; a state change counts only once the
/// new state has lasted `onset_steps` (on) or `offset_steps` (off) steps, and it is dated
/// at the first step of that run.
struct EventOptions {
  double translation_speed = 0.01;  ///< m/s: a point field moves above this
  double rotation_speed = 0.2;      ///< rad/s: a quaternion field turns above this
  double linear_rate = 0.01;        ///< m/s: a one-dimensional field in m changes above this
  double angular_rate = 0.05;       ///< rad/s: a one-dimensional field in rad changes above this
  int onset_steps = 3;
  int offset_steps = 5;
  /// Predicates (grasp predicates included) are debounced too: a change must last this
  /// many steps (contact flicker of one or two steps is bridged).
  int predicate_steps = 3;
  nlohmann::json ToJson() const;
};

/// What a task's description says about its signals, resolved once per task.
struct TaskSignals {
  /// Resolves the columns; throws appl::Error naming the task when its command schema has
  /// no gripper field ("gripper" or "grip").
  explicit TaskSignals(const tasks::TaskSpec& spec);

  /// A graspable object: a predicate "<name>_grasped" and, where the observation has
  /// them, the fields "<name>_pos" (point) and "<name>_quat" (quaternion).
  struct Object {
    std::string name;
    int grasp_predicate = -1;
    int pos_offset = -1;   ///< offset in the observation, or -1
    int quat_offset = -1;  ///< offset in the observation, or -1
  };
  /// A field whose motion is tracked.
  struct Moving {
    std::string field;
    int offset = 0;
    FieldKind kind = FieldKind::kPoint;  ///< kPoint, kQuat, or kScalar (articulation)
    std::string unit;                    ///< for articulations: "m" or "rad"
  };

  const tasks::TaskSpec& spec;
  std::string gripper_field;
  int gripper_column = -1;      ///< in the native command rows
  std::vector<Object> objects;  ///< in predicate order
  /// Point and quaternion fields, except those of the controlled body (fields sharing the
  /// "<prefix>_" of a point field of the action schema, e.g. the TCP's), then the
  /// one-dimensional scalar fields in m or rad: in schema order.
  std::vector<Moving> moving;
  std::vector<int> subgoals;    ///< predicates that are not grasp predicates, in order

  /// Index into `objects` whose grasp predicate is `predicate`, or -1.
  int ObjectOfPredicate(int predicate) const;
};

/// The events of one demonstration and the debounced signals they come from.
struct DemoEvents {
  int demo = 0;
  int steps = 0;
  std::vector<Event> events;  ///< by step, then by kind, then by subject order
  /// Per step: the gripper command closes (> 0).
  std::vector<uint8_t> closing;
  /// Per step and object (objects order): the debounced grasp predicate.
  std::vector<std::vector<uint8_t>> grasped;
  /// Per step and predicate (spec order): the debounced predicate value.
  std::vector<std::vector<uint8_t>> predicates;
  /// Per step: angular speed (rad/s) of each object's quaternion field (0 without one).
  std::vector<std::vector<double>> object_turn_rate;
  nlohmann::json ToJson() const;  ///< {demo, steps, events}
};

/// Extracts the events of one stored episode.  Throws appl::Error naming the demo when the
/// episode has no predicates (a file written before predicates were stored) or its rows
/// do not match the task's schemas.
DemoEvents ExtractEvents(const TaskSignals& signals, const data::DemoEpisode& episode,
                         const EventOptions& options = {});

/// Debounces a boolean signal: the output switches on after the input has been on for
/// `on_steps` consecutive steps and off after `off_steps` off steps, each change dated at
/// the first step of its run; the output starts at the input's first value.
std::vector<uint8_t> Debounce(const std::vector<uint8_t>& raw, int on_steps, int off_steps);

}  // namespace appl::library
