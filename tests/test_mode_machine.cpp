// The mode machine (docs/modes.md), transition by transition: every legal transition happens on
// its trigger and nothing else moves the mode; the per-code policy; the safe-stop reference's
// timing bounds; the operator reset; no allocation on the per-cycle path; bad parameters refused.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "tdvdc/firmware/mode_machine.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

using fw::FaultCode;
using fw::FaultEvent;
using fw::JointMask;
using fw::JointVec;
using fw::Mode;
using fw::ModeDecision;
using fw::ModeMachine;
using fw::ModeParams;
using testing::HasSubstr;

constexpr JointMask kAll = 0x3F;
constexpr JointMask bit(int j) { return static_cast<JointMask>(1u << j); }

const FaultCode kPassiveCodes[] = {FaultCode::kDriveReportedFault, FaultCode::kDriveEmcy,
                                   FaultCode::kTorqueTrackingResidual, FaultCode::kActuatorIneffective};
const FaultCode kStopCodes[] = {FaultCode::kFeedbackStale,  FaultCode::kHeartbeatTimeout,   FaultCode::kBootTimeout,
                                FaultCode::kBusError,       FaultCode::kEncoderFrozen,      FaultCode::kEncoderJump,
                                FaultCode::kTaskInfeasible, FaultCode::kConsecutiveOverruns};
const FaultCode kWarningCodes[] = {FaultCode::kNone};

ModeParams params(double period_s = 1e-3, int max_passive = 1) {
  ModeParams p;
  p.period_s = period_s;
  p.max_passive = max_passive;
  return p;
}

// A cycle's decision and the joints it made passive (its passive set less the one before: the
// drives the executive disables in this very cycle).
struct Step : ModeDecision {
  JointMask newly_passive = fw::kNoJoints;
};

// One cycle with at most one event; at rest unless told otherwise.
Step cycle(ModeMachine& m, FaultCode code = FaultCode::kNone, int joint = -1, bool feasible = true,
           const JointVec& qd = JointVec::Zero()) {
  const JointMask before = m.passive();
  const FaultEvent e{code, joint, 0};
  Step s{code == FaultCode::kNone ? m.onCycle(nullptr, 0, feasible, qd) : m.onCycle(&e, 1, feasible, qd)};
  s.newly_passive = static_cast<JointMask>(s.passive & ~before);
  return s;
}

// Drives the machine into kLatched from rest with `code` (a safe-stop code).
void latch(ModeMachine& m, FaultCode code = FaultCode::kFeedbackStale, int joint = 0) {
  ASSERT_EQ(cycle(m, code, joint).mode, Mode::kSafeStop);
  ASSERT_EQ(cycle(m).mode, Mode::kLatched);
}

// ---- Names and the policy table ------------------------------------------------------------------

TEST(ModeMachine, ModeNamesAndStableNumbers) {
  EXPECT_STREQ(fw::modeName(Mode::kFullyActuated), "fully_actuated");
  EXPECT_STREQ(fw::modeName(Mode::kUnderactuated), "underactuated");
  EXPECT_STREQ(fw::modeName(Mode::kSafeStop), "safe_stop");
  EXPECT_STREQ(fw::modeName(Mode::kLatched), "latched");
  EXPECT_STREQ(fw::modeName(static_cast<Mode>(9)), "unknown");
  EXPECT_EQ(static_cast<int>(Mode::kFullyActuated), 0);
  EXPECT_EQ(static_cast<int>(Mode::kUnderactuated), 1);
  EXPECT_EQ(static_cast<int>(Mode::kSafeStop), 2);
  EXPECT_EQ(static_cast<int>(Mode::kLatched), 3);
}

TEST(ModeMachine, PerCodePolicy) {
  for (FaultCode c : kPassiveCodes) EXPECT_EQ(fw::faultReaction(c), fw::FaultReaction::kPassive) << fw::faultName(c);
  for (FaultCode c : kStopCodes) EXPECT_EQ(fw::faultReaction(c), fw::FaultReaction::kSafeStop) << fw::faultName(c);
  for (FaultCode c : kWarningCodes) EXPECT_EQ(fw::faultReaction(c), fw::FaultReaction::kNone) << fw::faultName(c);
  // Every code of the table: warnings do nothing, hard faults do something.
  for (FaultCode c : fw::kAllFaultCodes) {
    EXPECT_EQ(fw::faultReaction(c) == fw::FaultReaction::kNone, fw::faultSeverity(c) == fw::Severity::kWarning)
        << fw::faultName(c);
  }
  for (FaultCode c : {FaultCode::kFeedbackStale, FaultCode::kBootTimeout, FaultCode::kEncoderFrozen,
                      FaultCode::kEncoderJump}) {
    EXPECT_TRUE(fw::makesUnobservable(c)) << fw::faultName(c);
  }
  for (FaultCode c : kPassiveCodes) EXPECT_FALSE(fw::makesUnobservable(c));
  EXPECT_FALSE(fw::makesUnobservable(FaultCode::kTaskInfeasible));
  EXPECT_FALSE(fw::makesUnobservable(FaultCode::kConsecutiveOverruns));
}

TEST(ModeMachine, DocsPolicyTableMatchesTheCode) {
  std::ifstream in(test::kDataDir + "/modes.md");
  ASSERT_TRUE(in) << "docs/modes.md missing";
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  for (FaultCode c : fw::kAllFaultCodes) {
    if (c == FaultCode::kNone) continue;
    const std::string key = std::string("| `") + fw::faultName(c) + "` |";
    int rows = 0;
    for (const std::string& l : lines) {
      if (l.find(key) == std::string::npos) continue;
      ++rows;
      EXPECT_THAT(l, HasSubstr(key + " " + fw::reactionName(fw::faultReaction(c)) + " |"));
    }
    EXPECT_EQ(rows, 1) << "docs/modes.md needs exactly one policy row for " << fw::faultName(c);
  }
}

// ---- Start-up --------------------------------------------------------------------------------------

TEST(ModeMachine, StartsFullyActuatedWithEveryDriveEnabled) {
  ModeMachine m(params());
  EXPECT_EQ(m.mode(), Mode::kFullyActuated);
  EXPECT_EQ(m.passive(), fw::kNoJoints);
  const Step d = cycle(m);
  EXPECT_EQ(d.mode, Mode::kFullyActuated);
  EXPECT_FALSE(d.mode_changed);
  EXPECT_EQ(d.enable, kAll);
  EXPECT_EQ(d.passive, fw::kNoJoints);
  EXPECT_EQ(d.newly_passive, fw::kNoJoints);
  EXPECT_FALSE(d.safe_stop_started);
  EXPECT_EQ(d.cause, FaultCode::kNone);
}

TEST(ModeMachine, ResetReturnsToStartUp) {
  ModeMachine m(params());
  cycle(m, FaultCode::kDriveEmcy, 2);
  latch(m);
  m.reset();
  EXPECT_EQ(m.mode(), Mode::kFullyActuated);
  EXPECT_EQ(m.passive(), fw::kNoJoints);
  EXPECT_EQ(m.unobservable(), fw::kNoJoints);
  EXPECT_EQ(m.cause(), FaultCode::kNone);
  EXPECT_EQ(m.timeSinceStop_s(), 0.0);
  EXPECT_EQ(cycle(m).enable, kAll);
}

// ---- fully_actuated -> underactuated ----------------------------------------------------------------

TEST(ModeMachine, DeadActuatorGoesUnderactuatedInTheSameCycle) {
  for (FaultCode c : kPassiveCodes) {
    for (int j = 0; j < fw::kNumJoints; ++j) {
      ModeMachine m(params());
      const Step d = cycle(m, c, j);
      SCOPED_TRACE(std::string(fw::faultName(c)) + " joint " + std::to_string(j));
      EXPECT_EQ(d.mode, Mode::kUnderactuated);
      EXPECT_TRUE(d.mode_changed);
      EXPECT_EQ(d.newly_passive, bit(j));  // disable THIS cycle
      EXPECT_EQ(d.passive, bit(j));
      EXPECT_EQ(d.enable, kAll & ~bit(j));
      EXPECT_FALSE(d.safe_stop_started);
      EXPECT_EQ(d.cause, c);
      EXPECT_EQ(m.causeJoint(), j);
      EXPECT_EQ(m.passive(), bit(j));
      // The next cycle: reported once, no repeat.
      const Step n = cycle(m);
      EXPECT_EQ(n.mode, Mode::kUnderactuated);
      EXPECT_FALSE(n.mode_changed);
      EXPECT_EQ(n.newly_passive, fw::kNoJoints);
      EXPECT_EQ(n.passive, bit(j));
    }
  }
}

TEST(ModeMachine, UnderactuatedStaysWithoutFurtherFaults) {
  ModeMachine m(params());
  cycle(m, FaultCode::kDriveReportedFault, 4);
  for (int k = 0; k < 10000; ++k) {
    const Step d = cycle(m);
    ASSERT_EQ(d.mode, Mode::kUnderactuated);
    ASSERT_EQ(d.passive, bit(4));  // never re-enabled by itself
  }
}

// ---- underactuated -> underactuated / safe_stop -------------------------------------------------

TEST(ModeMachine, SecondDeadActuatorWithMaxPassiveOneStops) {
  ModeMachine m(params());
  cycle(m, FaultCode::kDriveReportedFault, 4);
  JointVec qd = JointVec::Constant(0.5);
  const Step d = cycle(m, FaultCode::kDriveEmcy, 1, true, qd);
  EXPECT_EQ(d.mode, Mode::kSafeStop);
  EXPECT_TRUE(d.safe_stop_started);
  EXPECT_TRUE(d.mode_changed);
  EXPECT_EQ(d.newly_passive, bit(1));  // still disabled at once
  EXPECT_EQ(d.passive, bit(1) | bit(4));
  EXPECT_EQ(d.enable, kAll & ~(bit(1) | bit(4)));
  EXPECT_EQ(d.cause, FaultCode::kDriveEmcy);
  EXPECT_EQ(m.causeJoint(), 1);
}

TEST(ModeMachine, SecondDeadActuatorWithinMaxPassiveStaysUnderactuated) {
  ModeMachine m(params(1e-3, 2));
  cycle(m, FaultCode::kDriveReportedFault, 4);
  const Step d = cycle(m, FaultCode::kActuatorIneffective, 5);
  EXPECT_EQ(d.mode, Mode::kUnderactuated);
  EXPECT_FALSE(d.mode_changed);
  EXPECT_EQ(d.newly_passive, bit(5));
  EXPECT_EQ(d.passive, bit(4) | bit(5));
  EXPECT_EQ(d.cause, FaultCode::kActuatorIneffective);
  EXPECT_EQ(m.causeJoint(), 5);
  EXPECT_EQ(cycle(m, FaultCode::kDriveEmcy, 0).mode, Mode::kSafeStop);  // the third one is too many
}

TEST(ModeMachine, MaxPassiveZeroStopsOnTheFirstDeadActuator) {
  ModeMachine m(params(1e-3, 0));
  const Step d = cycle(m, FaultCode::kDriveReportedFault, 3);
  EXPECT_EQ(d.mode, Mode::kSafeStop);
  EXPECT_TRUE(d.safe_stop_started);
  EXPECT_EQ(d.newly_passive, bit(3));
  EXPECT_EQ(d.enable, kAll & ~bit(3));
}

TEST(ModeMachine, TwoDeadActuatorsInOneCycleStop) {
  ModeMachine m(params());
  const FaultEvent ev[] = {{FaultCode::kDriveEmcy, 2, 7}, {FaultCode::kDriveReportedFault, 4, 7}};
  const ModeDecision d = m.onCycle(ev, 2, true, JointVec::Zero());
  EXPECT_EQ(d.mode, Mode::kSafeStop);
  EXPECT_EQ(d.passive, bit(2) | bit(4));  // both disabled at once (none was passive before)
  EXPECT_EQ(d.cause, FaultCode::kDriveReportedFault);  // the one that exceeded max_passive
  EXPECT_EQ(m.causeJoint(), 4);
}

TEST(ModeMachine, FaultOnAnAlreadyPassiveJointChangesNothing) {
  ModeMachine m(params());
  const ModeDecision first = cycle(m, FaultCode::kDriveReportedFault, 4);
  for (FaultCode c : kPassiveCodes) {
    const Step d = cycle(m, c, 4);
    EXPECT_EQ(d.mode, Mode::kUnderactuated) << fw::faultName(c);
    EXPECT_FALSE(d.mode_changed);
    EXPECT_EQ(d.newly_passive, fw::kNoJoints);
    EXPECT_EQ(d.passive, bit(4));
    EXPECT_EQ(d.enable, first.enable);
    EXPECT_EQ(d.cause, FaultCode::kDriveReportedFault);  // still the first transition's cause
    EXPECT_EQ(m.causeJoint(), 4);
  }
}

TEST(ModeMachine, ActuatorFaultWithoutAJointStops) {
  for (int joint : {-1, 6, 100}) {
    ModeMachine m(params());
    const Step d = cycle(m, FaultCode::kDriveEmcy, joint);
    EXPECT_EQ(d.mode, Mode::kSafeStop) << joint;
    EXPECT_EQ(d.newly_passive, fw::kNoJoints);
    EXPECT_EQ(d.cause, FaultCode::kDriveEmcy);
  }
}

// ---- -> safe_stop ---------------------------------------------------------------------------------

TEST(ModeMachine, SafeStopCodesStopFromFullyActuated) {
  for (FaultCode c : kStopCodes) {
    ModeMachine m(params());
    const Step d = cycle(m, c, 2);
    SCOPED_TRACE(fw::faultName(c));
    EXPECT_EQ(d.mode, Mode::kSafeStop);  // straight there, no underactuated detour
    EXPECT_TRUE(d.safe_stop_started);
    EXPECT_TRUE(d.mode_changed);
    EXPECT_EQ(d.passive, fw::kNoJoints);
    EXPECT_EQ(d.newly_passive, fw::kNoJoints);
    // The observable active joints brake under control; a joint whose feedback is lost gets its
    // brake, and its drive holds until the brake bites (the hand-over), then is disabled.
    const fw::JointMask lost = fw::makesUnobservable(c) ? bit(2) : fw::kNoJoints;
    EXPECT_EQ(d.enable, kAll);
    EXPECT_EQ(d.holding, lost);
    EXPECT_EQ(d.brake, lost);
    EXPECT_EQ(d.cause, c);
    EXPECT_EQ(m.causeJoint(), 2);
    EXPECT_EQ(d.unobservable, lost);
  }
}

TEST(ModeMachine, SafeStopCodesStopFromUnderactuated) {
  for (FaultCode c : kStopCodes) {
    ModeMachine m(params());
    cycle(m, FaultCode::kDriveReportedFault, 4);
    const Step d = cycle(m, c, 1);
    SCOPED_TRACE(fw::faultName(c));
    EXPECT_EQ(d.mode, Mode::kSafeStop);
    EXPECT_TRUE(d.safe_stop_started);
    EXPECT_EQ(d.passive, bit(4));
    const fw::JointMask lost = fw::makesUnobservable(c) ? bit(1) : fw::kNoJoints;
    EXPECT_EQ(d.enable, kAll & ~bit(4));  // the lost joint holds until its brake bites
    EXPECT_EQ(d.holding, lost);            // never the passive one: its actuator is the fault
    EXPECT_EQ(d.brake, bit(4) | lost);  // the free passive joint is braked once stopping
    EXPECT_EQ(d.cause, c);
  }
}

TEST(ModeMachine, StaleFeedGoesStraightToSafeStopEvenOnAPassiveJoint) {
  ModeMachine m(params());
  cycle(m, FaultCode::kDriveReportedFault, 4);
  const Step d = cycle(m, FaultCode::kFeedbackStale, 4);
  EXPECT_EQ(d.mode, Mode::kSafeStop);
  EXPECT_EQ(d.unobservable, bit(4));
  EXPECT_EQ(d.cause, FaultCode::kFeedbackStale);
}

TEST(ModeMachine, BusErrorWithoutJointMakesEveryJointUnobservable) {
  ModeMachine m(params());
  const Step d = cycle(m, FaultCode::kBusError, -1);
  EXPECT_EQ(d.mode, Mode::kSafeStop);
  EXPECT_EQ(d.unobservable, kAll);
}

TEST(ModeMachine, InfeasibleTaskStops) {
  {
    ModeMachine m(params());
    const Step d = cycle(m, FaultCode::kNone, -1, false);
    EXPECT_EQ(d.mode, Mode::kSafeStop);
    EXPECT_TRUE(d.safe_stop_started);
    EXPECT_EQ(d.cause, FaultCode::kTaskInfeasible);
    EXPECT_EQ(m.causeJoint(), -1);
  }
  {
    ModeMachine m(params());
    cycle(m, FaultCode::kDriveReportedFault, 4);
    const Step d = cycle(m, FaultCode::kNone, -1, false);  // the new set cannot hold the task
    EXPECT_EQ(d.mode, Mode::kSafeStop);
    EXPECT_EQ(d.passive, bit(4));
    EXPECT_EQ(d.cause, FaultCode::kTaskInfeasible);
  }
  {
    // A dead actuator in a cycle the task is infeasible: disabled now, and a stop, not underactuated.
    ModeMachine m(params());
    const Step d = cycle(m, FaultCode::kDriveEmcy, 2, false);
    EXPECT_EQ(d.mode, Mode::kSafeStop);
    EXPECT_EQ(d.newly_passive, bit(2));
    EXPECT_EQ(d.cause, FaultCode::kTaskInfeasible);
  }
}

TEST(ModeMachine, WarningsChangeNothingInAnyMode) {
  auto check = [](ModeMachine& m) {
    const Mode before = m.mode();
    const JointMask passive = m.passive();
    const FaultCode cause = m.cause();
    for (FaultCode c : kWarningCodes) {
      for (int j = -1; j < fw::kNumJoints; ++j) {
        const Step d = cycle(m, c, j, true, JointVec::Zero());
        EXPECT_EQ(d.mode, before) << fw::faultName(c);
        EXPECT_FALSE(d.mode_changed);
        EXPECT_EQ(d.passive, passive);
        EXPECT_EQ(d.newly_passive, fw::kNoJoints);
        EXPECT_FALSE(d.safe_stop_started);
        EXPECT_EQ(d.cause, cause);
      }
    }
  };
  ModeMachine m(params());
  check(m);  // fully actuated
  cycle(m, FaultCode::kDriveEmcy, 5);
  check(m);  // underactuated
  // safe stop (moving, so it stays there while we check)
  ModeMachine s(params());
  JointVec qd = JointVec::Constant(1.0);
  ASSERT_EQ(cycle(s, FaultCode::kEncoderJump, 0, true, qd).mode, Mode::kSafeStop);
  const FaultEvent w{FaultCode::kNone, 1, 0};  // a warning: reported, nothing else
  for (int k = 0; k < 10; ++k) {
    const ModeDecision d = s.onCycle(&w, 1, true, qd);
    EXPECT_EQ(d.mode, Mode::kSafeStop);
    EXPECT_FALSE(d.safe_stop_started);
    EXPECT_EQ(d.cause, FaultCode::kEncoderJump);
  }
  ModeMachine l(params());
  latch(l);
  check(l);  // latched
}

// ---- safe_stop -> latched -------------------------------------------------------------------------

TEST(ModeMachine, SafeStopLastsAtLeastOneCycle) {
  ModeMachine m(params());
  const Step d0 = cycle(m, FaultCode::kFeedbackStale, 0);  // arm at rest
  EXPECT_EQ(d0.mode, Mode::kSafeStop);
  EXPECT_EQ(m.stopDuration_s(JointVec::Zero()), 0.0);
  const Step d1 = cycle(m);
  EXPECT_EQ(d1.mode, Mode::kLatched);
  EXPECT_TRUE(d1.mode_changed);
  EXPECT_FALSE(d1.safe_stop_started);
  EXPECT_EQ(d1.cause, FaultCode::kFeedbackStale);  // latched keeps the stop's cause
}

TEST(ModeMachine, NoLatchWhileMoving) {
  ModeMachine m(params());
  JointVec qd = JointVec::Zero();
  qd[2] = 0.5;
  ASSERT_EQ(cycle(m, FaultCode::kTaskInfeasible, -1, true, qd).mode, Mode::kSafeStop);
  // Long after the ramp should have ended, a joint still moving keeps the machine in safe stop.
  for (int k = 0; k < 2000; ++k) ASSERT_EQ(cycle(m, FaultCode::kNone, -1, true, qd).mode, Mode::kSafeStop);
  qd[2] = -0.02;  // above the threshold, other sign
  EXPECT_EQ(cycle(m, FaultCode::kNone, -1, true, qd).mode, Mode::kSafeStop);
  qd[2] = std::numeric_limits<double>::quiet_NaN();  // unknown speed is not "stopped"
  EXPECT_EQ(cycle(m, FaultCode::kNone, -1, true, qd).mode, Mode::kSafeStop);
  qd[2] = 0.009;
  EXPECT_EQ(cycle(m, FaultCode::kNone, -1, true, qd).mode, Mode::kLatched);
}

TEST(ModeMachine, NoLatchBeforeTheRampIsOver) {
  ModeMachine m(params(1e-3));
  JointVec qd = JointVec::Zero();
  qd[0] = 1.2;  // a = max(6, 1.2 / 0.4) = 6 rad/s^2: T = 0.2 s = 200 cycles
  ASSERT_EQ(cycle(m, FaultCode::kEncoderFrozen, 3, true, qd).mode, Mode::kSafeStop);
  EXPECT_NEAR(m.stopDuration_s(qd), 0.2, 1e-12);
  int latched_at = -1;
  for (int k = 1; k <= 400 && latched_at < 0; ++k) {
    if (cycle(m).mode == Mode::kLatched) latched_at = k;  // the arm reports rest at once
  }
  EXPECT_EQ(latched_at, 200);
}

TEST(ModeMachine, PassiveAndUnobservableJointsDoNotHoldTheLatchBack) {
  {
    // The passive joint swings on; the active ones are at rest.
    ModeMachine m(params());
    cycle(m, FaultCode::kDriveReportedFault, 4);
    ASSERT_EQ(cycle(m, FaultCode::kNone, -1, false).mode, Mode::kSafeStop);
    JointVec qd = JointVec::Zero();
    qd[4] = 2.0;
    EXPECT_EQ(cycle(m, FaultCode::kNone, -1, true, qd).mode, Mode::kLatched);
  }
  {
    // The stale joint's last reported speed stays 1 rad/s: not trusted.
    ModeMachine m(params());
    JointVec qd = JointVec::Zero();
    qd[1] = 1.0;
    ASSERT_EQ(cycle(m, FaultCode::kFeedbackStale, 1, true, qd).mode, Mode::kSafeStop);
    int k = 0;
    while (m.mode() == Mode::kSafeStop && k < 1000) {
      cycle(m, FaultCode::kNone, -1, true, qd);
      ++k;
    }
    EXPECT_EQ(m.mode(), Mode::kLatched);
    EXPECT_LE(k * 1e-3, m.params().max_stop_time_s + 1e-9);
  }
}

TEST(ModeMachine, DeadActuatorDuringSafeStopIsDisabledAtOnce) {
  ModeMachine m(params());
  const JointVec qd = JointVec::Constant(1.0);
  ASSERT_EQ(cycle(m, FaultCode::kConsecutiveOverruns, -1, true, qd).mode, Mode::kSafeStop);
  const Step d = cycle(m, FaultCode::kDriveEmcy, 3, true, qd);
  EXPECT_EQ(d.mode, Mode::kSafeStop);
  EXPECT_FALSE(d.mode_changed);
  EXPECT_FALSE(d.safe_stop_started);
  EXPECT_EQ(d.newly_passive, bit(3));
  EXPECT_EQ(d.enable, kAll & ~bit(3));
  EXPECT_EQ(d.cause, FaultCode::kConsecutiveOverruns);
  // Further safe-stop codes, infeasibility: the stop simply continues (no restart of the ramp).
  const double t = m.timeSinceStop_s();
  const ModeDecision e = cycle(m, FaultCode::kEncoderFrozen, 0, false, qd);
  EXPECT_EQ(e.mode, Mode::kSafeStop);
  EXPECT_FALSE(e.safe_stop_started);
  EXPECT_EQ(e.unobservable, bit(0));
  EXPECT_NEAR(m.timeSinceStop_s(), t + 1e-3, 1e-12);
}

// ---- latched: no automatic recovery -----------------------------------------------------------------

TEST(ModeMachine, NoAutomaticReturnFromLatched) {
  ModeMachine m(params());
  cycle(m, FaultCode::kDriveEmcy, 5);
  latch(m, FaultCode::kEncoderJump, 1);
  const int hold = static_cast<int>(std::ceil(m.params().brake_hold_s / m.params().period_s - 1e-9));
  for (int k = 0; k < 20000; ++k) {
    const Step d = cycle(m);  // healthy, feasible, at rest: still latched
    ASSERT_EQ(d.mode, Mode::kLatched);
    ASSERT_EQ(d.passive, bit(5));
    if (k >= hold) {
      ASSERT_EQ(d.enable, fw::kNoJoints);  // latched: every drive off (after the hand-over), every brake on
    }
    ASSERT_EQ(d.brake, kAll);
  }
  // New faults are recorded but nothing leaves the latch.
  const Step d = cycle(m, FaultCode::kDriveReportedFault, 0);
  EXPECT_EQ(d.mode, Mode::kLatched);
  EXPECT_EQ(d.newly_passive, bit(0));
  EXPECT_EQ(d.passive, bit(0) | bit(5));
  EXPECT_EQ(cycle(m, FaultCode::kTaskInfeasible).mode, Mode::kLatched);
}

// ---- Brake hand-over ------------------------------------------------------------------------------

// Every joint with a working actuator holds for exactly ceil(brake_hold_s / period_s) cycles after
// its brake is requested, then its drive is disabled; a passive joint never holds.
TEST(ModeMachine, DrivesHoldUntilTheirBrakesHaveHadTimeToBite) {
  for (double hold_s : {0.0, 0.01, 0.024, 0.1}) {
    ModeParams p = params(1e-4);
    p.brake_hold_s = hold_s;
    ModeMachine m(p);
    const int hold = static_cast<int>(std::ceil(hold_s / 1e-4 - 1e-9));
    SCOPED_TRACE("brake_hold_s " + std::to_string(hold_s));
    cycle(m, FaultCode::kDriveReportedFault, 4);  // joint 5 passive, free
    // Joint 2's encoder freezes: a stop; joint 2 braked at once, holding until its brake bites.
    // Moving at 1 rad/s when it stops: the ramp (1/6 s) outlasts the longest hand-over here.
    const JointVec qd = JointVec::Constant(1.0);
    int held = 0, passive_unbraked = 0;
    Step d = cycle(m, FaultCode::kEncoderFrozen, 1, true, qd);
    ASSERT_EQ(d.mode, Mode::kSafeStop);
    for (int k = 0; k < hold + 10 && d.mode == Mode::kSafeStop; ++k) {
      EXPECT_TRUE(fw::inMask(d.brake, 1));
      EXPECT_FALSE(fw::inMask(d.enable, 4)) << "the passive joint never holds";
      EXPECT_FALSE(fw::inMask(d.holding, 4));
      // `braked`: the brake has had the hand-over time to bite (the end of the holding for joint
      // 2; the same count for the passive joint 5, braked from the stop's first cycle).
      EXPECT_EQ(d.braked & ~d.brake, fw::kNoJoints);
      EXPECT_EQ(fw::inMask(d.braked, 1), !fw::inMask(d.holding, 1)) << k;
      if (!fw::inMask(d.braked, 4)) {
        EXPECT_EQ(passive_unbraked, k);
        ++passive_unbraked;
      }
      if (fw::inMask(d.enable, 1)) {
        EXPECT_TRUE(fw::inMask(d.holding, 1));
        EXPECT_EQ(held, k) << "held from the first cycle, without a gap";
        ++held;
      }
      d = cycle(m, FaultCode::kNone, -1, true, qd);
    }
    EXPECT_EQ(d.mode, Mode::kSafeStop);
    EXPECT_EQ(held, hold) << "held exactly the hand-over time";
    EXPECT_EQ(passive_unbraked, hold) << "the passive joint is taken as braked after the same time";
    // At rest the stop ends in the latch: every non-passive drive holds again for the hand-over.
    while (d.mode != Mode::kLatched) d = cycle(m);
    int latched_hold = 0;
    for (int k = 0; k < hold + 10; ++k) {
      EXPECT_EQ(d.brake, kAll);
      if (d.enable != fw::kNoJoints) {
        // joint 2's brake was requested long ago: it is not held again; joint 5 is passive
        EXPECT_EQ(d.enable, kAll & ~bit(1) & ~bit(4));
        EXPECT_EQ(d.holding, d.enable);
        ++latched_hold;
      }
      d = cycle(m);
    }
    EXPECT_EQ(latched_hold, hold);
  }
}

TEST(ModeMachine, BrakeHoldOutOfRangeIsRefusedByName) {
  ModeParams p = params();
  p.brake_hold_s = -0.001;
  EXPECT_THROW(
      {
        try {
          ModeMachine m(p);
        } catch (const std::invalid_argument& e) {
          EXPECT_THAT(e.what(), HasSubstr("brake_hold_s"));
          throw;
        }
      },
      std::invalid_argument);
  p.brake_hold_s = 0.2;
  EXPECT_THROW(ModeMachine{p}, std::invalid_argument);
}

// ---- operatorReset --------------------------------------------------------------------------------

TEST(ModeMachine, ResetRefusedInFullyActuatedAndSafeStop) {
  ModeMachine m(params());
  EXPECT_FALSE(m.operatorReset(kAll));
  EXPECT_EQ(m.mode(), Mode::kFullyActuated);
  const JointVec qd = JointVec::Constant(1.0);
  cycle(m, FaultCode::kDriveReportedFault, 4);
  ASSERT_EQ(cycle(m, FaultCode::kFeedbackStale, 0, true, qd).mode, Mode::kSafeStop);
  for (JointMask rejoin : {fw::kNoJoints, bit(4), kAll}) {
    EXPECT_FALSE(m.operatorReset(rejoin));  // never while braking
    EXPECT_EQ(m.mode(), Mode::kSafeStop);
    EXPECT_EQ(m.passive(), bit(4));
  }
  const Step d = cycle(m, FaultCode::kNone, -1, true, qd);
  EXPECT_EQ(d.mode, Mode::kSafeStop);
  EXPECT_EQ(d.passive, bit(4));  // nothing re-enabled
}

TEST(ModeMachine, ResetFromLatchedToFullyActuated) {
  ModeMachine m(params());
  cycle(m, FaultCode::kDriveEmcy, 5);
  latch(m, FaultCode::kFeedbackStale, 2);
  ASSERT_EQ(m.unobservable(), bit(2));
  EXPECT_TRUE(m.operatorReset(bit(5)));
  EXPECT_EQ(m.mode(), Mode::kFullyActuated);
  EXPECT_EQ(m.passive(), fw::kNoJoints);
  EXPECT_EQ(m.unobservable(), fw::kNoJoints);
  EXPECT_EQ(m.timeSinceStop_s(), 0.0);
  const Step d = cycle(m);
  EXPECT_EQ(d.mode, Mode::kFullyActuated);
  EXPECT_TRUE(d.mode_changed);
  EXPECT_EQ(d.passive, fw::kNoJoints);  // joint 5 rejoined: its drive enabled again
  EXPECT_EQ(d.enable, kAll);
  EXPECT_EQ(d.cause, FaultCode::kNone);
  EXPECT_EQ(m.causeJoint(), -1);
  const Step n = cycle(m);
  EXPECT_FALSE(n.mode_changed);
  EXPECT_EQ(n.enable, kAll);
  // The machine works again from scratch.
  EXPECT_EQ(cycle(m, FaultCode::kDriveEmcy, 1).mode, Mode::kUnderactuated);
}

TEST(ModeMachine, ResetFromLatchedWithoutPassiveJoints) {
  ModeMachine m(params());
  latch(m, FaultCode::kEncoderFrozen, 0);
  EXPECT_TRUE(m.operatorReset(fw::kNoJoints));
  EXPECT_EQ(m.mode(), Mode::kFullyActuated);
  const Step d = cycle(m);
  EXPECT_TRUE(d.mode_changed);
  EXPECT_EQ(d.passive, fw::kNoJoints);
  EXPECT_EQ(d.enable, kAll);
}

TEST(ModeMachine, ResetFromLatchedKeepingPassiveJoints) {
  ModeMachine m(params());
  cycle(m, FaultCode::kDriveEmcy, 4);
  ASSERT_EQ(cycle(m, FaultCode::kDriveEmcy, 5).mode, Mode::kSafeStop);  // two passive > max_passive
  ASSERT_EQ(cycle(m).mode, Mode::kLatched);
  EXPECT_FALSE(m.operatorReset(fw::kNoJoints));  // would leave 2 > max_passive passive joints
  EXPECT_FALSE(m.operatorReset(bit(0)));         // joint 0 is not passive: same
  EXPECT_EQ(m.mode(), Mode::kLatched);
  EXPECT_EQ(m.passive(), bit(4) | bit(5));
  EXPECT_TRUE(m.operatorReset(bit(5)));
  EXPECT_EQ(m.mode(), Mode::kUnderactuated);
  EXPECT_EQ(m.passive(), bit(4));
  const Step d = cycle(m);
  EXPECT_EQ(d.mode, Mode::kUnderactuated);
  EXPECT_TRUE(d.mode_changed);
  EXPECT_EQ(d.passive, bit(4));  // joint 5 rejoined
  EXPECT_EQ(d.enable, kAll & ~bit(4));
}

TEST(ModeMachine, ResetFromUnderactuated) {
  ModeMachine m(params(1e-3, 2));
  cycle(m, FaultCode::kDriveEmcy, 4);
  cycle(m, FaultCode::kDriveEmcy, 5);
  EXPECT_FALSE(m.operatorReset(fw::kNoJoints));  // nothing to re-enable
  EXPECT_FALSE(m.operatorReset(bit(0) | 0xC0));  // not passive (and bits beyond the joints ignored)
  EXPECT_EQ(m.passive(), bit(4) | bit(5));
  EXPECT_TRUE(m.operatorReset(bit(4)));
  EXPECT_EQ(m.mode(), Mode::kUnderactuated);
  Step d = cycle(m);
  EXPECT_FALSE(d.mode_changed);
  EXPECT_EQ(d.passive, bit(5));
  EXPECT_EQ(d.enable, kAll & ~bit(5));  // joint 4 rejoined
  EXPECT_TRUE(m.operatorReset(kAll));
  EXPECT_EQ(m.mode(), Mode::kFullyActuated);
  d = cycle(m);
  EXPECT_TRUE(d.mode_changed);
  EXPECT_EQ(d.passive, fw::kNoJoints);  // joint 5 rejoined
  EXPECT_EQ(d.enable, kAll);
  EXPECT_FALSE(m.operatorReset(kAll));  // fully actuated: refused
}

// ---- The safe-stop reference ------------------------------------------------------------------------

TEST(SafeStopReference, StopsWithinHalfASecondAndIsContinuous) {
  ModeParams p = params(1e-4);
  ModeMachine m(p);
  JointVec q0, v0;
  q0 << 0.1, -1.2, 1.6, 0.3, -0.8, 2.0;
  v0 << 2.094, -2.094, 3.14, -3.14, 0.3, 0.0;  // UR10 limits: base joints 120 deg/s, wrists 180 deg/s
  const double T = m.stopDuration_s(v0);
  EXPECT_LE(T, p.max_stop_time_s + 1e-12);
  EXPECT_NEAR(T, 0.4, 1e-12);  // 3.14 rad/s needs 7.85 rad/s^2 to stop in 0.4 s
  fw::JointReference prev, ref, first;
  m.safeStopReference(q0, v0, 0.0, first);
  // Braking in the very first cycle: the reference decelerates at t = 0.
  for (int j = 0; j < 5; ++j) {
    EXPECT_EQ(first.q_rad[j], q0[j]);
    EXPECT_EQ(first.qd_rad_s[j], v0[j]);
    EXPECT_LT(first.qdd_rad_s2[j] * v0[j], 0.0) << j;
    EXPECT_GE(std::abs(first.qdd_rad_s2[j]), p.stop_decel_rad_s2[j]);
  }
  EXPECT_EQ(first.qdd_rad_s2[5], 0.0);  // not moving: held
  const double dt = p.period_s;
  prev = first;
  double stopped_at = -1.0;
  for (int k = 1; k <= 8000; ++k) {  // 0.8 s
    const double t = k * dt;
    m.safeStopReference(q0, v0, t, ref);
    for (int j = 0; j < fw::kNumJoints; ++j) {
      const double a = std::max(p.stop_decel_rad_s2[j], std::abs(v0[j]) / p.max_stop_time_s);
      // Continuous q and qd, consistent with qd and qdd (trapezoid rule is exact for a ramp).
      ASSERT_LE(std::abs(ref.qd_rad_s[j] - prev.qd_rad_s[j]), a * dt + 1e-12) << j << " t " << t;
      // (exact within a segment; the sample that straddles the end of the ramp is off by < a dt^2)
      ASSERT_NEAR(ref.q_rad[j] - prev.q_rad[j], 0.5 * (ref.qd_rad_s[j] + prev.qd_rad_s[j]) * dt, a * dt * dt + 1e-12)
          << j << " t " << t;
      // Never reverses, never speeds up.
      ASSERT_GE(ref.qd_rad_s[j] * v0[j], 0.0);
      ASSERT_LE(std::abs(ref.qd_rad_s[j]), std::abs(prev.qd_rad_s[j]) + 1e-15);
    }
    if (stopped_at < 0 && ref.qd_rad_s.cwiseAbs().maxCoeff() == 0.0) stopped_at = t;
    prev = ref;
  }
  EXPECT_GT(stopped_at, 0.0);
  EXPECT_LE(stopped_at, 0.5 - dt);  // plus at most one period of braking latency: <= 500 ms
  // Held afterwards at the stopping distance v0^2 / 2a.
  for (int j = 0; j < fw::kNumJoints; ++j) {
    const double a = std::max(p.stop_decel_rad_s2[j], std::abs(v0[j]) / p.max_stop_time_s);
    EXPECT_NEAR(ref.q_rad[j], q0[j] + v0[j] * std::abs(v0[j]) / (2 * a), 1e-12) << j;
    EXPECT_EQ(ref.qd_rad_s[j], 0.0);
    EXPECT_EQ(ref.qdd_rad_s2[j], 0.0);
  }
}

TEST(SafeStopReference, SlowJointsUseTheMinimumDeceleration) {
  ModeMachine m(params());
  JointVec v0 = JointVec::Zero();
  v0[0] = 2.094;  // 2.094 / 6 = 0.349 s < 0.4 s
  EXPECT_NEAR(m.stopDuration_s(v0), 2.094 / 6.0, 1e-12);
  fw::JointReference ref;
  m.safeStopReference(JointVec::Zero(), v0, 0.1, ref);
  EXPECT_NEAR(ref.qdd_rad_s2[0], -6.0, 1e-12);
  EXPECT_NEAR(ref.qd_rad_s[0], 2.094 - 0.6, 1e-12);
}

TEST(SafeStopReference, PassiveJointsHeldAndBadInputsSafe) {
  ModeMachine m(params());
  cycle(m, FaultCode::kDriveEmcy, 4);
  JointVec q0 = JointVec::Constant(0.5);
  JointVec v0 = JointVec::Constant(1.0);
  fw::JointReference ref;
  m.safeStopReference(q0, v0, 0.05, ref);
  EXPECT_EQ(ref.q_rad[4], 0.5);
  EXPECT_EQ(ref.qd_rad_s[4], 0.0);
  EXPECT_EQ(ref.qdd_rad_s2[4], 0.0);
  EXPECT_LT(ref.qd_rad_s[0], 1.0);
  // Negative or NaN time: t = 0.
  m.safeStopReference(q0, v0, -1.0, ref);
  EXPECT_EQ(ref.qd_rad_s[0], 1.0);
  m.safeStopReference(q0, v0, std::numeric_limits<double>::quiet_NaN(), ref);
  EXPECT_EQ(ref.qd_rad_s[0], 1.0);
  EXPECT_EQ(ref.q_rad[0], 0.5);
  // A non-finite start speed: hold the position, never a NaN reference.
  v0[1] = std::numeric_limits<double>::infinity();
  v0[2] = std::numeric_limits<double>::quiet_NaN();
  m.safeStopReference(q0, v0, 0.1, ref);
  for (int j : {1, 2}) {
    EXPECT_EQ(ref.q_rad[j], 0.5);
    EXPECT_EQ(ref.qd_rad_s[j], 0.0);
    EXPECT_EQ(ref.qdd_rad_s2[j], 0.0);
  }
  EXPECT_LE(m.stopDuration_s(v0), m.params().max_stop_time_s);
}

// The executive's loop in miniature: the machine decides the stop, the arm tracks the stop
// reference exactly, the machine latches within the bound.
TEST(SafeStopReference, MachineLatchesWithinHalfASecondFromFullSpeed) {
  const ModeParams p = params(1e-4);
  ModeMachine m(p);
  JointVec q = test::loadedPose();
  JointVec qd;
  qd << 2.094, -2.094, 3.14, 3.14, -3.14, 3.14;
  Step d = cycle(m, FaultCode::kFeedbackStale, 0, true, qd);
  ASSERT_TRUE(d.safe_stop_started);
  const JointVec q_stop = q;
  const JointVec qd_stop = qd;
  EXPECT_TRUE(m.stopVelocity() == qd_stop);
  fw::JointReference ref;
  long k = 0;
  while (m.mode() == Mode::kSafeStop && k < 20000) {
    m.safeStopReference(q_stop, qd_stop, m.timeSinceStop_s(), ref);
    if (k == 0) {
      EXPECT_EQ(m.timeSinceStop_s(), 0.0);
      EXPECT_LT(ref.qdd_rad_s2[1] * qd_stop[1], 0.0);  // braking in the first cycle
    }
    q = ref.q_rad;
    qd = ref.qd_rad_s + ref.qdd_rad_s2 * p.period_s;  // the arm follows
    d = cycle(m, FaultCode::kNone, -1, true, qd);
    ++k;
  }
  EXPECT_EQ(m.mode(), Mode::kLatched);
  EXPECT_LE(static_cast<double>(k) * p.period_s, 0.5);
  EXPECT_GE(static_cast<double>(k) * p.period_s, m.stopDuration_s(qd_stop) - 1e-9);
}

// ---- Real-time contract -----------------------------------------------------------------------------

TEST(ModeMachine, PerCycleCallsAreNoexcept) {
  ModeMachine m(params());
  const JointVec v = JointVec::Zero();
  fw::JointReference ref;
  const fw::MonitorOutput mo;
  static_assert(noexcept(m.onCycle(nullptr, 0, true, v)));
  static_assert(noexcept(m.onCycle(mo, true, v)));
  static_assert(noexcept(m.operatorReset(0)));
  static_assert(noexcept(m.safeStopReference(v, v, 0.0, ref)));
  static_assert(noexcept(m.reset()));
  static_assert(noexcept(m.mode()));
  static_assert(noexcept(m.passive()));
  static_assert(noexcept(fw::modeName(Mode::kLatched)));
  static_assert(noexcept(fw::faultReaction(FaultCode::kNone)));
  SUCCEED();
}

TEST(ModeMachine, OnCycleAllocatesNothing) {
  ModeMachine m(params(1e-4));
  fw::MonitorOutput mo;
  fw::JointReference ref;
  JointVec qd = JointVec::Constant(1.0);
  const JointVec q0 = JointVec::Zero();
  long allocations = 0;
  int latched_cycles = 0;
  {
    test::CountAllocations count;
    for (int k = 0; k < 40000; ++k) {
      mo.count = 0;
      if (k % 10000 == 100) mo.events[static_cast<std::size_t>(mo.count++)] = {FaultCode::kDriveEmcy, 4, 0};
      if (k % 10000 == 200) mo.events[static_cast<std::size_t>(mo.count++)] = {FaultCode::kNone, -1, 0};
      if (k % 10000 == 300) mo.events[static_cast<std::size_t>(mo.count++)] = {FaultCode::kFeedbackStale, 1, 0};
      if (m.mode() == Mode::kSafeStop) {
        m.safeStopReference(q0, m.stopVelocity(), m.timeSinceStop_s(), ref);
        qd = ref.qd_rad_s;
      }
      const ModeDecision d = m.onCycle(mo, true, qd);
      if (d.mode == Mode::kLatched && ++latched_cycles % 1000 == 0) {
        m.operatorReset(0x3F);
        qd.setConstant(1.0);
      }
    }
    allocations = count.allocations();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_GE(latched_cycles, 1000);  // every mode was visited
}

// ---- Parameters ---------------------------------------------------------------------------------------

TEST(ModeParams, DefaultsAreValidAndMeetTheBounds) {
  const ModeParams p;
  EXPECT_NO_THROW(fw::validate(p));
  EXPECT_LE(p.period_s, 0.024);
  EXPECT_LE(p.max_stop_time_s + p.period_s, 0.5);
  EXPECT_EQ(p.max_passive, 1);
  EXPECT_EQ(p.stopped_speed_rad_s, 0.01);
  // The UR10's base joints stop from 2.094 rad/s at the minimum deceleration within the bound.
  EXPECT_LE(2.094 / p.stop_decel_rad_s2.minCoeff(), p.max_stop_time_s);
}

TEST(ModeParams, BadValuesRefusedWithNameValueAndRange) {
  struct Case {
    const char* key;
    void (*spoil)(ModeParams&);
  };
  const Case cases[] = {
      {"period_s", [](ModeParams& p) { p.period_s = 0.0; }},
      {"period_s", [](ModeParams& p) { p.period_s = -1e-4; }},
      {"period_s", [](ModeParams& p) { p.period_s = 0.03; }},  // braking could start after 24 ms
      {"period_s", [](ModeParams& p) { p.period_s = std::numeric_limits<double>::quiet_NaN(); }},
      {"stop_decel_rad_s2", [](ModeParams& p) { p.stop_decel_rad_s2[3] = 0.0; }},
      {"stop_decel_rad_s2", [](ModeParams& p) { p.stop_decel_rad_s2[0] = -6.0; }},
      {"stop_decel_rad_s2", [](ModeParams& p) { p.stop_decel_rad_s2[5] = std::numeric_limits<double>::infinity(); }},
      {"max_stop_time_s", [](ModeParams& p) { p.max_stop_time_s = 0.0; }},
      {"max_stop_time_s", [](ModeParams& p) { p.max_stop_time_s = 0.5; }},  // + period > 0.5 s
      {"max_stop_time_s", [](ModeParams& p) { p.max_stop_time_s = 2.0; }},
      {"stopped_speed_rad_s", [](ModeParams& p) { p.stopped_speed_rad_s = 0.0; }},
      {"stopped_speed_rad_s", [](ModeParams& p) { p.stopped_speed_rad_s = 1.0; }},
      {"max_passive", [](ModeParams& p) { p.max_passive = -1; }},
      {"max_passive", [](ModeParams& p) { p.max_passive = 6; }},
  };
  for (const Case& c : cases) {
    ModeParams p;
    c.spoil(p);
    try {
      fw::validate(p);
      ADD_FAILURE() << c.key << ": accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_THAT(e.what(), HasSubstr(c.key));
      EXPECT_THAT(e.what(), HasSubstr("expected"));
    }
    EXPECT_THROW(ModeMachine{p}, std::invalid_argument) << c.key;
  }
  // Edges that are allowed.
  ModeParams p;
  p.period_s = 0.024;
  p.max_stop_time_s = 0.476;
  p.max_passive = 0;
  EXPECT_NO_THROW(fw::validate(p));
  p.max_passive = 5;
  EXPECT_NO_THROW(fw::validate(p));
}

TEST(ModeParams, MessageNamesTheValue) {
  ModeParams p;
  p.max_passive = 7;
  try {
    fw::validate(p);
    FAIL() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("max_passive = 7"));
    EXPECT_THAT(e.what(), HasSubstr("[0, 5]"));
  }
}

// ---- per-joint policy, feasibility check, brakes ------------------------------------------------

TEST(ModeMachine, PerJointPolicyStopsOnAChosenJoint) {
  fw::ModeParams p = params();
  p.on_actuator_fault[1] = fw::ActuatorFaultPolicy::kSafeStop;  // a dead shoulder never goes passive
  ModeMachine m(p);
  const Step d = cycle(m, FaultCode::kDriveReportedFault, 1);
  EXPECT_EQ(d.mode, Mode::kSafeStop);
  EXPECT_EQ(d.newly_passive, bit(1));  // zero torque there in this cycle
  EXPECT_EQ(d.brake, bit(1));          // and its brake on
  EXPECT_EQ(d.cause, FaultCode::kDriveReportedFault);
  ModeMachine other(p);
  EXPECT_EQ(cycle(other, FaultCode::kDriveReportedFault, 4).mode, Mode::kUnderactuated);  // other joints unchanged
}

TEST(ModeMachine, FeasibilityIsAskedForTheCandidatePassiveSet) {
  struct OnlyWrist final : fw::FeasibilityCheck {
    mutable fw::JointMask asked = 0xFF;
    [[nodiscard]] bool feasible(fw::JointMask passive) const noexcept override {
      asked = passive;
      return (passive & ~bit(4) & ~bit(5)) == 0;  // only wrist joints may go passive
    }
  };
  const OnlyWrist check;
  {
    ModeMachine m(params());
    const FaultEvent e{FaultCode::kDriveReportedFault, 4, 0};
    const ModeDecision d = m.onCycle(&e, 1, &check, JointVec::Zero());
    EXPECT_EQ(check.asked, bit(4));
    EXPECT_EQ(d.mode, Mode::kUnderactuated);
    EXPECT_EQ(d.brake, fw::kNoJoints);  // the passive joint stays free
  }
  {
    ModeMachine m(params());
    const FaultEvent e{FaultCode::kActuatorIneffective, 1, 0};
    const ModeDecision d = m.onCycle(&e, 1, &check, JointVec::Zero());
    EXPECT_EQ(check.asked, bit(1));
    EXPECT_EQ(d.mode, Mode::kSafeStop);
    EXPECT_EQ(d.cause, FaultCode::kTaskInfeasible);
    EXPECT_EQ(m.causeJoint(), 1);
    EXPECT_EQ(d.brake, bit(1));
  }
}

}  // namespace
}  // namespace tdvdc
