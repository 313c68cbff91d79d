// The configuration printed resolved, as YAML with its defaults filled in (`tdvdc check-config`,
// `tdvdcd --check`; docs/cli.md "check-config"): the device's sections, the firmware's, a model
// file. One printer for both programs, so that a box and the host show a device file alike.
#pragma once

#include <cstdio>
#include <string>
#include <string_view>

#include "config/device_file.hpp"
#include "tdvdc/firmware/firmware_config.hpp"
#include "tdvdc/firmware/robot_model.hpp"

namespace tdvdc::app {

// A scalar as YAML: plain when it cannot be mistaken for anything else, double-quoted otherwise.
std::string yamlString(const std::string& s);
std::string num(double v);
std::string num(int v);
std::string num(std::uint32_t v);
std::string num(std::uint64_t v);
std::string boolean(bool b);
std::string list(const fw::JointVec& v);
std::string list(const fw::Vec3& v);
std::string matrix(const fw::Mat3& m);

class Printer {
 public:
  explicit Printer(std::FILE* out) : out_(out) {}
  void kv(std::string_view key, const std::string& value) { line(std::string(key) + ": " + value); }
  void open(std::string_view key) {
    line(std::string(key) + ":");
    ++depth_;
  }
  // "- key: value" opening a list entry; the entry's further keys follow with close() after.
  void item(std::string_view key, const std::string& value) {
    line("- " + std::string(key) + ": " + value);
    ++depth_;
  }
  void close() { --depth_; }
  void comment(const std::string& text) { line("# " + text); }
  void document(const std::string& text) { std::fprintf(out_, "--- # %s\n", text.c_str()); }
  void line(const std::string& text) { std::fprintf(out_, "%*s%s\n", 2 * depth_, "", text.c_str()); }

 private:
  std::FILE* out_;
  int depth_ = 0;
};

// controller, bus (with each interface's budget), executive, rt, telemetry, flight_recorder_dir.
void printDeviceSections(Printer& p, const config::DeviceConfig& c);
// trajectory, task, fault_handling, fault_monitor, reactions, feasibility, lambda_per_s,
// velocity_filter_hz, estimator, controllers.
void printFirmware(Printer& p, const fw::FirmwareConfig& f, const fw::TaskPath& path);
// A model file the loader accepted, at `path`.
void printModel(Printer& p, const std::string& path, const fw::RobotModel& m);
// A whole device file: its keys in file order, then its nominal model file as a second document.
void printDevice(Printer& p, const config::DeviceConfig& c);

}  // namespace tdvdc::app
