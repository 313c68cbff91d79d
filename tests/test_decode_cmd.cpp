// `tdvdc decode` (app/src/decode_cmd.hpp): candump log lines decoded through the CiA 402 codec,
// on the examples of docs/protocol.md; refused frames come back with their status, bad lines with
// their line number. The capture of a real run is checked against its telemetry by the HIL test
// hil_decode_capture (tests/hil/check_decode.sh).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include "decode_cmd.hpp"
#include "test_support.hpp"

namespace tdvdc {
namespace {

using app::DecodedFrame;

std::vector<DecodedFrame> decode(app::CaptureDecoder& d, const std::string& line, std::string* error = nullptr) {
  std::vector<DecodedFrame> out;
  std::string e;
  const bool ok = d.decodeLine(line, 7, out, e);
  if (error != nullptr) *error = e;
  EXPECT_EQ(ok, error == nullptr) << line << ": " << e;
  return out;
}

DecodedFrame one(app::CaptureDecoder& d, const std::string& line) {
  const std::vector<DecodedFrame> v = decode(d, line);
  EXPECT_EQ(v.size(), 1u) << line;
  return v.empty() ? DecodedFrame{} : v[0];
}

constexpr double kTwoPi = 2.0 * std::numbers::pi;

TEST(Decode, TheProtocolPagesExamplesWithTheDefaultScaling) {
  app::CaptureDecoder d(app::defaultDecodeSetup());
  const DecodedFrame t1 = one(d, "(1699999999.123456) vcan0 181#3700E8030000");
  EXPECT_EQ(t1.line, 7u);
  EXPECT_EQ(t1.time, "1699999999.123456");
  EXPECT_EQ(t1.interface, "vcan0");
  EXPECT_EQ(t1.id, "181");
  EXPECT_EQ(t1.kind, "tpdo1");
  EXPECT_EQ(t1.node, 1);
  EXPECT_EQ(t1.joint, 1);
  EXPECT_EQ(t1.status, "ok");
  EXPECT_EQ(*t1.statusword, 0x0037);
  EXPECT_EQ(t1.state, "operation_enabled");
  EXPECT_EQ(*t1.position_counts, 1000);
  EXPECT_EQ(*t1.position_rad, 1000 * kTwoPi / (1 << 20));  // 5.99 mrad

  const DecodedFrame r = one(d, "(1699999999.123457) vcan0 201#0F00E80300");
  EXPECT_EQ(r.kind, "rpdo1");
  EXPECT_EQ(*r.controlword, 0x000F);
  EXPECT_EQ(r.command, "enable_operation");
  EXPECT_EQ(*r.target_torque_permille, 1000);
  EXPECT_DOUBLE_EQ(*r.target_torque_Nm, 1.0);  // 1000 per mille of the default 1000 mN.m
  EXPECT_FALSE(*r.brake);
  const DecodedFrame r4 = one(d, "204#0000000001");
  EXPECT_EQ(r4.command, "disable_voltage");
  EXPECT_TRUE(*r4.brake);
  EXPECT_EQ(r4.time, "");

  const DecodedFrame t2 = one(d, "(1699999999.123458) vcan0 286#FFFFFFFF0CFE");
  EXPECT_EQ(t2.kind, "tpdo2");
  EXPECT_EQ(t2.joint, 6);
  EXPECT_EQ(*t2.velocity, -1);
  EXPECT_EQ(t2.velocity_unit, "counts/s");
  EXPECT_EQ(*t2.velocity_rad_s, -kTwoPi / (1 << 20));
  EXPECT_EQ(*t2.torque_permille, -500);
  EXPECT_DOUBLE_EQ(*t2.torque_Nm, -0.5);

  const DecodedFrame e = one(d, "(1699999999.123459) vcan0 085#227181DEADBEEF00");
  EXPECT_EQ(e.kind, "emcy");
  EXPECT_EQ(e.node, 5);
  EXPECT_EQ(*e.emcy_code, 0x7122);
  EXPECT_EQ(*e.emcy_register, 0x81);
  EXPECT_EQ(e.emcy_manufacturer, "DEADBEEF00");
  EXPECT_EQ(e.emcy_meaning, "motor error or commutation malfunction");
  EXPECT_EQ(one(d, "085#0000000000000000").emcy_meaning, "error reset / no error");

  const DecodedFrame hb = one(d, "(1699999999.123460) vcan0 77F#05");
  EXPECT_EQ(hb.kind, "heartbeat");
  EXPECT_EQ(hb.nmt_state, "operational");
  EXPECT_EQ(hb.note, "master");
  EXPECT_EQ(one(d, "703#00").nmt_state, "boot_up");

  const DecodedFrame nmt = one(d, "000#8205");
  EXPECT_EQ(nmt.kind, "nmt");
  EXPECT_EQ(nmt.nmt_command, "reset_communication");
  EXPECT_EQ(*nmt.nmt_target, 5);
  EXPECT_EQ(one(d, "000#0100").nmt_command, "start");

  const DecodedFrame s0 = one(d, "080#");
  EXPECT_EQ(s0.kind, "sync");
  EXPECT_FALSE(s0.sync_counter);
  EXPECT_EQ(*one(d, "080#05").sync_counter, 5);

  // The power states of the statusword table.
  EXPECT_EQ(one(d, "182#40020000000000").status, "wrong_dlc");
  EXPECT_EQ(one(d, "182#400200000000").state, "switch_on_disabled");
  EXPECT_EQ(one(d, "182#080200000000").state, "fault");
  EXPECT_EQ(one(d, "182#310200000000").state, "ready_to_switch_on");
}

TEST(Decode, RefusedFramesComeBackWithTheirStatusAndBadLinesWithAnError) {
  app::CaptureDecoder d(app::defaultDecodeSetup());
  EXPECT_EQ(one(d, "181#37").status, "wrong_dlc");
  EXPECT_EQ(one(d, "201#0F00E80302").status, "out_of_range");  // outputs bits 1-7
  EXPECT_EQ(one(d, "701#85").status, "out_of_range");          // the guarding toggle
  EXPECT_EQ(one(d, "080#00").status, "out_of_range");          // SYNC counter 0
  EXPECT_EQ(one(d, "201##10F00E80300").status, "wrong_frame_type");  // FD where classic is mapped
  EXPECT_EQ(one(d, "181##13700E8030000").status, "wrong_dlc");  // FD on 180+n: the 48-byte aggregate
  const DecodedFrame unknown = one(d, "7FF#CA7E");
  EXPECT_EQ(unknown.kind, "unknown");
  EXPECT_EQ(unknown.status, "unknown_id");
  EXPECT_EQ(one(d, "581#4300100000000000").status, "not_decoded");  // SDO: set-up only
  EXPECT_EQ(one(d, "12345678#DEAD").id, "12345678");

  const DecodedFrame err = one(d, "(1699999999.000001) vcan0 20000040#0000000000000000");
  EXPECT_EQ(err.kind, "error_frame");
  EXPECT_EQ(err.error_classes, "bus_off");
  EXPECT_EQ(one(d, "20000044#0004000000000000").error_classes, "controller+bus_off");

  std::string error;
  EXPECT_TRUE(decode(d, "(1699999999.12345) vcan0 181#3700E8030000", &error).empty());
  EXPECT_NE(error.find("bad_timestamp"), std::string::npos) << error;
  EXPECT_TRUE(decode(d, "(1699999999.123456) vcan0 181#3700E80300000", &error).empty());
  EXPECT_NE(error.find("bad_data"), std::string::npos) << error;
  EXPECT_TRUE(decode(d, "DROPCOUNT: dropped 3 CAN frames on 'vcan0' socket (total drops 3)", &error).empty());
  EXPECT_NE(error.find("DROPCOUNT"), std::string::npos) << error;
  // Blank lines give nothing and are not errors.
  std::vector<DecodedFrame> out;
  EXPECT_TRUE(d.decodeLine("  \r\n", 1, out, error));
  EXPECT_TRUE(out.empty());
}

TEST(Decode, UnconfiguredNodesGiveRawValuesAndTheFaultResetEdgeIsTold) {
  app::CaptureDecoder d(app::defaultDecodeSetup());
  const DecodedFrame raw = one(d, "187#3700E8030000");
  EXPECT_EQ(raw.joint, -1);
  EXPECT_EQ(*raw.position_counts, 1000);
  EXPECT_FALSE(raw.position_rad);
  EXPECT_EQ(raw.note, "node not configured: raw values only");

  EXPECT_EQ(one(d, "203#8000000000").note, "bit 7 set, no earlier controlword seen");
  EXPECT_EQ(one(d, "201#0000000000").command, "disable_voltage");
  const DecodedFrame edge = one(d, "201#8000000000");
  EXPECT_EQ(edge.command, "fault_reset");
  EXPECT_EQ(edge.note, "fault reset edge (bit 7 0 -> 1)");
  EXPECT_EQ(one(d, "201#8000000000").note, "bit 7 held (no new edge)");
  EXPECT_EQ(one(d, "201#0600000000").command, "shutdown");
  EXPECT_EQ(one(d, "201#0700000000").command, "switch_on");
  EXPECT_EQ(one(d, "201#0200000000").command, "quick_stop");
  EXPECT_EQ(one(d, "201#0F01000000").command, "enable_operation+halt");
}

TEST(Decode, CanFdAggregatesGiveOneRowPerSlot) {
  app::CaptureDecoder d(app::defaultDecodeSetup());
  // docs/protocol.md's FD command example.
  const std::vector<DecodedFrame> cmd = decode(
      d, std::string("200##1") + "0F00E80300" + "0700000000" + "0600000000" + "8000000000" + "0000000001" + "0F00FFFF00" + "0000");
  ASSERT_EQ(cmd.size(), 6u);
  EXPECT_EQ(cmd[0].kind, "fd_command");
  EXPECT_EQ(cmd[0].command, "enable_operation");
  EXPECT_EQ(*cmd[0].target_torque_permille, 1000);
  EXPECT_EQ(cmd[3].command, "fault_reset");
  EXPECT_TRUE(*cmd[4].brake);
  EXPECT_EQ(cmd[5].joint, 6);
  EXPECT_EQ(*cmd[5].target_torque_permille, -1);
  std::string fb = "181##1";
  for (int j = 0; j < 6; ++j) fb += "3700E8030000F401";  // operation enabled, 1000 counts, 500 per mille
  const std::vector<DecodedFrame> axes = decode(d, fb);
  ASSERT_EQ(axes.size(), 6u);
  EXPECT_EQ(axes[2].kind, "fd_feedback");
  EXPECT_EQ(axes[2].joint, 3);
  EXPECT_EQ(axes[2].state, "operation_enabled");
  EXPECT_DOUBLE_EQ(*axes[2].torque_Nm, 0.5);
  EXPECT_FALSE(axes[2].velocity);  // not in the FD layout
}

TEST(Decode, TheRunFilesScalingAndInterfaces) {
  const config::RunConfig run = config::loadRunConfig(test::kDataDir + "/runs/paper_ur10_j5_vcan.yaml");
  app::CaptureDecoder d(app::decodeSetupFrom(run));
  // Joint 2: 50 N.m rated, 2^24 counts; joint 5: 10 N.m rated.
  const DecodedFrame r2 = one(d, "(1.000000) vcan0 202#0F00E80300");
  EXPECT_DOUBLE_EQ(*r2.target_torque_Nm, 50.0);
  const DecodedFrame r5 = one(d, "(1.000000) vcan0 205#0F00E80300");
  EXPECT_DOUBLE_EQ(*r5.target_torque_Nm, 10.0);
  EXPECT_EQ(*one(d, "(1.000000) vcan0 182#370000000001").position_rad, 16777216 * kTwoPi / 16777216.0);
  // Another interface name: the run file's one interface is meant.
  EXPECT_DOUBLE_EQ(*one(d, "(1.000000) can0 205#0F00E80300").target_torque_Nm, 10.0);
  ASSERT_EQ(d.unmatchedInterfaces().size(), 1u);
  EXPECT_EQ(d.unmatchedInterfaces()[0], "can0");
}

TEST(Decode, TheCommandReportsBadLinesByNumberAndDecodesTheRest) {
  const test::ScopedTempDir dir("tdvdc_decode_");
  const std::string log = (dir.path() / "capture.log").string();
  {
    std::ofstream f(log);
    f << "(1699999999.123456) vcan0 181#3700E8030000\n"
      << "(1699999999.123457) vcan0 181#37\n"
      << "garbage\n"
      << "(1699999999.123458) vcan0 080#\n";
  }
  std::FILE* out = std::tmpfile();
  std::FILE* err = std::tmpfile();
  ASSERT_NE(out, nullptr);
  ASSERT_NE(err, nullptr);
  EXPECT_EQ(app::runDecode(log, app::defaultDecodeSetup(), app::DecodeFormat::kCsv, out, err), 1);
  const auto slurp = [](std::FILE* f) {
    std::string s;
    std::rewind(f);
    for (int c = std::fgetc(f); c != EOF; c = std::fgetc(f)) s += static_cast<char>(c);
    return s;
  };
  const std::string csv = slurp(out);
  const std::string msg = slurp(err);
  EXPECT_NE(msg.find("capture.log:3: bad_id"), std::string::npos) << msg;
  EXPECT_NE(msg.find("4 lines, 3 frames (1 not decoded or refused by the codec), 1 bad lines"), std::string::npos) << msg;
  // Header + 3 rows, every row as many cells as the header.
  std::vector<std::string> lines;
  std::size_t start = 0;
  for (std::size_t nl = csv.find('\n'); nl != std::string::npos; start = nl + 1, nl = csv.find('\n', start)) {
    lines.push_back(csv.substr(start, nl - start));
  }
  ASSERT_EQ(lines.size(), 4u) << csv;
  const auto cells = [](const std::string& l) { return std::count(l.begin(), l.end(), ',') + 1; };
  for (const std::string& l : lines) EXPECT_EQ(cells(l), cells(lines[0])) << l;
  EXPECT_EQ(lines[1].rfind("1,1699999999.123456,vcan0,,181,181#3700E8030000,tpdo1,1,1,ok,,,,,,0x0037,operation_enabled,1000,", 0), 0u)
      << lines[1];
  EXPECT_NE(lines[2].find(",wrong_dlc,"), std::string::npos) << lines[2];
  std::fclose(out);
  std::fclose(err);

  // The text and JSON forms of the same frame.
  app::CaptureDecoder d(app::defaultDecodeSetup());
  std::vector<DecodedFrame> v;
  std::string e;
  ASSERT_TRUE(d.decodeLine("(1699999999.123456) vcan0 181#3700E8030000", 1, v, e));
  EXPECT_EQ(app::decodeTextLine(v[0]),
            "(1699999999.123456) vcan0 181#3700E8030000       TPDO1 1 (joint 1)     statusword 0x0037 operation_enabled, "
            "position 1000 counts = 0.00599211245 rad\n");
  EXPECT_EQ(app::decodeJsonLine(v[0]),
            "{\"line\":1,\"time_s\":\"1699999999.123456\",\"interface\":\"vcan0\",\"id\":\"181\",\"frame\":\"181#3700E8030000\","
            "\"kind\":\"tpdo1\",\"node\":1,\"joint\":1,\"status\":\"ok\",\"statusword\":55,\"state\":\"operation_enabled\","
            "\"position_counts\":1000,\"position_rad\":0.0059921124526782854}\n");
}

}  // namespace
}  // namespace tdvdc
