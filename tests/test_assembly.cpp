// The firmware assembly (fw::FirmwareAssembly), the bus adapter (hal::ControlLoop) and the one
// place that joins them with a backend (app::FirmwareLoop): what they share, what crosses the
// bus in each direction, and what the backend declares.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "config/scenario_file.hpp"
#include "firmware_loop.hpp"
#include "tdvdc/firmware/assembly.hpp"
#include "tdvdc/hal/control_loop.hpp"
#include "tdvdc/firmware/chain.hpp"
#include "tdvdc/sim_hal/sim_drives.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

config::Scenario detectScenario() {
  config::Scenario s = config::loadScenario(test::kDataDir + "/scenarios/paper_ur10_j5_detect.yaml");
  s.experiment.faults.clear();
  return s;
}

sim::FaultSpec faultAt(sim::FaultKind kind, int joint, double at_s) { return test::faultSpec(kind, joint, -1, at_s); }

TEST(Assembly, OneControlModelIsSharedByControllerTaskAndFeasibility) {
  const config::Scenario s = detectScenario();
  app::FirmwareLoop fl(s, app::LoopOptions{});
  const fw::FirmwareAssembly& a = fl.firmware();
  EXPECT_EQ(&a.task().chain(), &a.model().chain()) << "the task computes on the shared chain";
  EXPECT_DOUBLE_EQ(a.model().gamma(), s.firmware.controllers.td_vdc->gamma) << "TD-VDC's gamma-scaled chain";
  EXPECT_DOUBLE_EQ(a.model().scaledChain().link[1].mass_kg, a.model().gamma() * a.model().chain().link[1].mass_kg);
  ASSERT_NE(a.feasibility(), nullptr);
  ASSERT_NE(a.monitor(), nullptr);
  ASSERT_NE(a.modes(), nullptr);
  EXPECT_EQ(a.flightRecorder(), nullptr) << "asked for none";
  ASSERT_NE(a.controller().tdeEstimate_Nm(), nullptr) << "TD-VDC offers its estimate on the interface";

  app::LoopOptions baseline;
  baseline.controller = fw::ControllerKind::kSmcPflc;
  app::FirmwareLoop smc(s, baseline);
  EXPECT_EQ(smc.firmware().controller().tdeEstimate_Nm(), nullptr) << "no TDE: no estimate";
  EXPECT_DOUBLE_EQ(smc.firmware().model().gamma(), 1.0);
}

TEST(Assembly, FlightRecorderHoldsTwoSecondsBeforeAndHalfASecondAfterAtAnyPeriod) {
  for (const double T : {1e-4, 1e-3}) {
    config::Scenario s = detectScenario();
    s.firmware.period_s = T;
    s.plant.sim.period_s = T;
    s.firmware.controllers.td_vdc->period_s = T;
    app::LoopOptions o;
    o.flight_recorder = true;
    app::FirmwareLoop fl(s, o);
    ASSERT_NE(fl.firmware().flightRecorder(), nullptr);
    EXPECT_EQ(fl.firmware().flightRecorder()->capacity(), static_cast<std::size_t>(std::llround(2.5 / T))) << T;
  }
}

TEST(Assembly, AControllerTheScenarioDoesNotListIsRefusedByName) {
  config::Scenario s = detectScenario();
  s.firmware.controllers.ctc.reset();
  app::LoopOptions o;
  o.controller = fw::ControllerKind::kCtc;
  try {
    app::FirmwareLoop fl(s, o);
    FAIL() << "accepted an unlisted controller";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'ctc'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("td_vdc"), std::string::npos) << "names what is listed: " << e.what();
  }
}

TEST(Assembly, TheMonitorTakesTheCommandLatencyTheBusDeclares) {
  for (const int delay : {0, 1, 2}) {
    config::Scenario s = detectScenario();
    s.plant.sim.transport_delay_cycles = delay;
    app::FirmwareLoop fl(s, app::LoopOptions{});
    EXPECT_EQ(fl.bus().commandLatencyCycles(), delay);
    ASSERT_NE(fl.firmware().monitor(), nullptr);
    EXPECT_EQ(fl.firmware().monitor()->params().torque_feedback_delay_cycles, delay);
  }
}

TEST(SimulatedDrives, ATrippedDriveClearsOnlyOnARisingFaultResetEdge) {
  sim::SimOptions o = sim::SimOptions::ideal();
  sim::FaultSpec trip = faultAt(sim::FaultKind::kDriveTrip, 2, 0.0);
  trip.at_cycle = 5;
  o.faults.push_back(trip);
  sim::SimulatedDrives drives(test::cb3Model(), o);
  hal::BusFeedback fb;
  drives.reset(test::homePose(), fw::JointVec::Zero(), fb);
  hal::BusCommands cmd;
  for (auto& d : cmd.drive) d = {0.0, true, true, false};  // fault reset held high from the start
  auto faulted = [&] { return hal::statusword::isFault(fb.drive[1].statusword); };
  for (int k = 0; k < 20; ++k) drives.cycle(cmd, fb);
  EXPECT_TRUE(faulted()) << "a level is no edge: the trip stays latched";
  EXPECT_EQ(fb.drive[1].error_code, hal::emcy::kMotorCommutation);
  cmd.drive[1].fault_reset = false;
  for (int k = 0; k < 5; ++k) drives.cycle(cmd, fb);
  EXPECT_TRUE(faulted()) << "nothing clears by itself";
  cmd.drive[1].fault_reset = true;
  drives.cycle(cmd, fb);
  EXPECT_FALSE(faulted()) << "the rising edge clears it";
  EXPECT_TRUE(hal::statusword::isOperationEnabled(fb.drive[1].statusword));
  EXPECT_EQ(fb.drive[1].error_code, hal::emcy::kNoError);
}

TEST(ControlLoop, AnOperatorResetSendsTheDrivesAFaultResetEdgeThatClearsATrip) {
  // Joint 5's drive trips at 2 s (latched: Fault + EMCY, disabled); the monitor confirms it, the
  // mode machine continues underactuated. The operator resets at 3 s: the loop sends one cycle of
  // fault reset, the drive clears, joint 5 rejoins and the arm is back on its path.
  config::Scenario s = detectScenario();
  s.experiment.faults.push_back(faultAt(sim::FaultKind::kDriveTrip, 5, 2.0));
  app::FirmwareLoop fl(s, app::LoopOptions{});
  hal::ControlLoop& loop = fl.loop();
  const fw::Chain plant_chain = fw::makeChain(s.plant.model);
  const double T = s.firmware.period_s;
  int reset_cycles = 0, faulted_before_reset = 0;
  long first_reset_cycle = -1;
  for (long k = 0; k < 45000; ++k) {
    if (k == 30000) {
      ASSERT_EQ(fl.cycle().mode(), fw::Mode::kUnderactuated);
      ASSERT_TRUE(loop.operatorReset(1u << 4));
    }
    loop.step(static_cast<double>(k) * T, T);
    if (loop.busCommands().drive[4].fault_reset) {
      ++reset_cycles;
      if (first_reset_cycle < 0) first_reset_cycle = k;
    }
    if (k > 21000 && k < 30000 && hal::statusword::isFault(loop.feedback().drive[4].statusword)) ++faulted_before_reset;
  }
  EXPECT_EQ(faulted_before_reset, 30000 - 21000 - 1) << "the trip holds until the reset";
  EXPECT_EQ(reset_cycles, 1) << "one cycle high: a rising edge, low again after it";
  EXPECT_EQ(first_reset_cycle, 30000) << "in the first cycle after the reset";
  EXPECT_TRUE(hal::statusword::isOperationEnabled(loop.feedback().drive[4].statusword));
  EXPECT_EQ(fl.cycle().mode(), fw::Mode::kFullyActuated);
  EXPECT_EQ(fl.cycle().passive(), fw::kNoJoints);
  const sim::SimulatedDrives& drives = *fl.simulated();
  const double err_m =
      (fl.firmware().task().desired().p_W_m - fw::flangePose(plant_chain, drives.plant().position()).translation()).norm();
  EXPECT_LT(err_m, 1e-3) << "back on the path";
}

// The raw simulated drives (codec none) read a simulated bus-off as the CAN master and the
// in-process codec bus do: bus_off (0x106) on every joint once, kPartial (no answers), not the
// generic bus_error of a failed exchange.
TEST(ControlLoop, ASimulatedBusOffRaisesBusOffOnEveryJointOnceAndStopsTheArm) {
  config::Scenario s = detectScenario();
  s.experiment.faults.push_back(faultAt(sim::FaultKind::kBusOff, 1, 2.0));
  app::FirmwareLoop fl(s, app::LoopOptions{});
  hal::ControlLoop& loop = fl.loop();
  const double T = s.firmware.period_s;
  int events = 0;
  long first_event_cycle = -1;
  for (long k = 0; k < 30000; ++k) {
    loop.step(static_cast<double>(k) * T, T);
    for (int i = 0; i < loop.busEventCount(); ++i) {
      EXPECT_EQ(loop.busEvent(i).code, fw::FaultCode::kBusOff);
      EXPECT_EQ(loop.busEvent(i).joint, i) << "one event per joint of the bus";
      if (first_event_cycle < 0) first_event_cycle = k;
      ++events;
    }
  }
  EXPECT_EQ(loop.lastStatus(), hal::CycleStatus::kPartial);
  EXPECT_EQ(events, 6) << "raised once per outage, on every joint";
  EXPECT_EQ(first_event_cycle, 20001) << "read in the cycle after the failed exchange";
  EXPECT_EQ(fl.cycle().firstFault().code, fw::FaultCode::kBusOff);
  EXPECT_EQ(fl.cycle().mode(), fw::Mode::kLatched) << "a safe stop, latched; nothing resumes by itself";
}

// The simulated drives with faults only a backend finds (a CAN controller's state): injected
// through DriveBus::takeEvents, as the SocketCAN backend reports them.
class BackendFaults final : public hal::DriveBus {
 public:
  explicit BackendFaults(sim::SimulatedDrives& inner) : inner_(inner) {}
  void start(hal::BusFeedback& first) override { inner_.start(first); }
  [[nodiscard]] int numDrives() const noexcept override { return inner_.numDrives(); }
  [[nodiscard]] double periodSeconds() const noexcept override { return inner_.periodSeconds(); }
  [[nodiscard]] int commandLatencyCycles() const noexcept override { return inner_.commandLatencyCycles(); }
  hal::CycleStatus cycle(const hal::BusCommands& c, hal::BusFeedback& fb) noexcept override {
    ++cycles_;
    return inner_.cycle(c, fb);
  }
  int takeEvents(fw::FaultEvent* out, int capacity) noexcept override {
    int n = 0;
    if (cycles_ == kWarningCycle && n < capacity) out[n++] = {fw::FaultCode::kBusErrorPassive, -1, cycles_};
    if (cycles_ == kBusOffCycle) {
      for (int j = 0; j < 6 && n < capacity; ++j) out[n++] = {fw::FaultCode::kBusOff, j, cycles_};
    }
    return n;
  }
  static constexpr std::uint64_t kWarningCycle = 5000, kBusOffCycle = 15000;

 private:
  sim::SimulatedDrives& inner_;
  std::uint64_t cycles_ = 0;
};

TEST(ControlLoop, TheBackendsOwnFaultsReachTheModeMachine) {
  config::Scenario s = detectScenario();
  sim::SimulatedDrives drives(s.plant.model, s.simOptions());
  BackendFaults bus(drives);
  fw::AssemblyOptions ao;
  ao.horizon_s = s.experiment.duration_s;
  ao.command_latency_cycles = bus.commandLatencyCycles();
  ao.flight_recorder = true;
  fw::FirmwareAssembly firmware(s.firmware, s.experiment.path, ao);
  drives.setInitialState(firmware.task().startJoints() + s.experiment.initial_offset_rad, fw::JointVec::Zero());
  hal::ControlLoop loop(firmware.cycle(), bus);
  ASSERT_NE(firmware.flightRecorder(), nullptr);
  hal::BusFeedback first;
  bus.start(first);
  loop.start(first);
  const double T = s.firmware.period_s;
  int warnings = 0, bus_offs = 0;
  for (long k = 0; k < 25000; ++k) {
    loop.step(static_cast<double>(k) * T, T);
    for (int i = 0; i < loop.busEventCount(); ++i) {
      warnings += loop.busEvent(i).code == fw::FaultCode::kBusErrorPassive ? 1 : 0;
      bus_offs += loop.busEvent(i).code == fw::FaultCode::kBusOff ? 1 : 0;
    }
    if (k == 14000) {
      EXPECT_EQ(firmware.cycle().mode(), fw::Mode::kFullyActuated) << "a warning changes nothing";
      EXPECT_EQ(firmware.cycle().firstFault().code, fw::FaultCode::kNone) << "a warning is not the first fault";
      EXPECT_EQ(firmware.cycle().record().fault_code, 0);
      EXPECT_FALSE(firmware.flightRecorder()->frozen()) << "a warning does not spend the recorder's freeze";
    }
  }
  EXPECT_EQ(warnings, 1);
  EXPECT_EQ(firmware.cycle().warnings(), 1u) << "counted, as data";
  EXPECT_EQ(bus_offs, 6);
  EXPECT_EQ(firmware.cycle().firstFault().code, fw::FaultCode::kBusOff) << "the hard fault is the first fault";
  EXPECT_TRUE(firmware.flightRecorder()->frozen()) << "frozen on the bus-off, 0.5 s before the end";
  std::vector<fw::CycleRecord> history;
  ASSERT_GT(firmware.flightRecorder()->snapshot(history), 0u);
  // Frozen by the bus-off (cycle 15000) plus the 0.5 s after it, not by the warning at 5000.
  EXPECT_LT(history.front().cycle, BackendFaults::kBusOffCycle) << "the history before the bus-off";
  EXPECT_GT(history.back().cycle, BackendFaults::kBusOffCycle) << "and its aftermath, not the warning's";
  EXPECT_EQ(firmware.cycle().mode(), fw::Mode::kLatched) << "bus-off: a safe stop, then the latch";
  EXPECT_EQ(firmware.cycle().decision().cause, fw::FaultCode::kBusOff);
}

TEST(ControlLoop, ADriveThatStaysOutOfOperationEnabledGoesPassiveAfterTheEnableTimeout) {
  // Joint 5's drive drops to switch-on-disabled at 2 s without a fault bit or an EMCY. The
  // drives' own start-up (switched on from disabled in the first cycles) raises nothing.
  config::Scenario s = detectScenario();
  s.experiment.faults.push_back(faultAt(sim::FaultKind::kDriveNotEnabled, 5, 2.0));
  app::FirmwareLoop fl(s, app::LoopOptions{});
  const double T = s.firmware.period_s;
  const int timeout = s.firmware.monitor.enable_timeout_cycles;
  for (long k = 0; k < 30000; ++k) fl.loop().step(static_cast<double>(k) * T, T);
  const fw::FaultEvent& f = fl.cycle().firstFault();
  EXPECT_EQ(f.code, fw::FaultCode::kDriveNotEnabled) << fw::faultName(f.code);
  EXPECT_EQ(f.joint, 4);
  // The fault acts from cycle 20000; the sample of cycle 20000 is the first to show it.
  EXPECT_EQ(static_cast<long>(f.cycle), 20001 + timeout) << "after exactly the enable timeout";
  EXPECT_EQ(fl.cycle().mode(), fw::Mode::kUnderactuated) << "the actuator is gone, the encoder reports: passive";
  EXPECT_EQ(fl.cycle().passive(), 1u << 4);
}

}  // namespace
}  // namespace tdvdc
