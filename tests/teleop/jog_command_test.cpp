// The control channel's jog line (firmware/c3-teleop/jog_command.hpp).
#include "jog_command.hpp"

#include <sstream>

#include <gtest/gtest.h>

namespace c3::teleop {
namespace {

std::vector<std::string> words(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> w;
  for (std::string s; in >> s;) {
    w.push_back(s);
  }
  return w;
}

TEST(JogCommand, JointBaseToolAndTwist) {
  std::string err;
  auto r = parse_jog(words("jog left joint 3 -0.5"), &err);
  ASSERT_TRUE(r.has_value()) << err;
  EXPECT_EQ(r->arm, 0);
  EXPECT_EQ(r->frame, rt::JogFrame::kJoint);
  EXPECT_EQ(r->axis, (std::array<double, 6>{0, 0, -0.5, 0, 0, 0}));
  r = parse_jog(words("jog right base rz +1"), &err);
  ASSERT_TRUE(r.has_value()) << err;
  EXPECT_EQ(r->arm, 1);
  EXPECT_EQ(r->frame, rt::JogFrame::kBase);
  EXPECT_EQ(r->axis, (std::array<double, 6>{0, 0, 0, 0, 0, 1}));
  r = parse_jog(words("jog left tool 0.1 0 -0.2 0 0.3 0"), &err);
  ASSERT_TRUE(r.has_value()) << err;
  EXPECT_EQ(r->frame, rt::JogFrame::kTool);
  EXPECT_EQ(r->axis, (std::array<double, 6>{0.1, 0, -0.2, 0, 0.3, 0}));
}

TEST(JogCommand, EverythingElseIsAUsageError) {
  for (const char* bad : {"jog",
                          "jog left",
                          "jog both joint 1 0.5",
                          "jog left joint 0 0.5",
                          "jog left joint 7 0.5",
                          "jog left joint 12 0.5",
                          "jog left joint 1 1.5",
                          "jog left joint 1 nan",
                          "jog left joint 1 inf",
                          "jog left joint 1 0.5x",
                          "jog left world x 0.5",
                          "jog left base w 0.5",
                          "jog left base x",
                          "jog left tool 1 0 0 0 0",
                          "jog left tool 1 0 0 0 0 2",
                          "jog left joint 1 0.5 extra",
                          "jog left joint 1 +-1",
                          "jog left joint 1 ++1",
                          "jog left base x +-0.5",
                          "jog left tool 0 0 0 0 0 +-0.1"}) {
    std::string err;
    EXPECT_FALSE(parse_jog(words(bad), &err).has_value()) << bad;
    EXPECT_NE(err.find("usage: jog"), std::string::npos) << bad;
  }
}

}  // namespace
}  // namespace c3::teleop
