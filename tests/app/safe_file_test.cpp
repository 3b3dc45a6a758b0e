// safe_file.hpp: writes never go through what a folder holds, reads only regular files of
// bounded size (issue 30, ADR 0108).
#include "c3/app/safe_file.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

namespace {

namespace fs = std::filesystem;

class SafeFile : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string t = (fs::temp_directory_path() / "c3-safe-file-XXXXXX").string();
    ASSERT_NE(::mkdtemp(t.data()), nullptr);
    dir_ = t;
    outside_ = dir_ / "outside.txt";
    std::ofstream(outside_) << "untouched\n";
  }
  void TearDown() override { fs::remove_all(dir_); }

  [[nodiscard]] std::string outside_text() const {
    std::ifstream in(outside_);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }

  fs::path dir_;
  fs::path outside_;
};

TEST_F(SafeFile, CreateNewRefusesASymlinkAndAnExistingFile) {
  const fs::path link = dir_ / "report.md";
  fs::create_symlink(outside_, link);
  std::string err;
  EXPECT_LT(c3::app::create_new_file(link.string(), &err), 0);
  EXPECT_NE(err.find("report.md"), std::string::npos) << err;
  EXPECT_EQ(c3::app::fopen_new(outside_.string(), &err), nullptr);
  EXPECT_NE(err.find("already exists"), std::string::npos) << err;
  EXPECT_EQ(outside_text(), "untouched\n");
  const fs::path dangling = dir_ / "dangling.csv";
  fs::create_symlink(dir_ / "nowhere", dangling);
  EXPECT_LT(c3::app::create_new_file(dangling.string(), &err), 0);
  EXPECT_FALSE(fs::exists(dir_ / "nowhere"));
  std::FILE* f = c3::app::fopen_new((dir_ / "new.csv").string(), &err);
  ASSERT_NE(f, nullptr) << err;
  std::fclose(f);
}

TEST_F(SafeFile, ReplaceReplacesTheLinkNotItsTarget) {
  const fs::path link = dir_ / "report.json";
  fs::create_symlink(outside_, link);
  ASSERT_EQ(c3::app::replace_file(link.string(), "{}\n"), std::nullopt);
  EXPECT_EQ(outside_text(), "untouched\n");
  EXPECT_FALSE(fs::is_symlink(link));
  std::string err;
  EXPECT_EQ(c3::app::read_regular_file(link.string(), 100, &err),
            std::optional<std::string>("{}\n"));
  ASSERT_EQ(::mkfifo((dir_ / "fifo.csv").c_str(), 0600), 0);
  EXPECT_EQ(c3::app::replace_file((dir_ / "fifo.csv").string(), "x"), std::nullopt);
  EXPECT_TRUE(fs::is_regular_file(dir_ / "fifo.csv"));
  fs::create_directory(dir_ / "adir");
  EXPECT_NE(c3::app::replace_file((dir_ / "adir").string(), "x"), std::nullopt);
  for (const auto& e : fs::directory_iterator(dir_)) {  // no temporary left behind
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
  }
}

TEST_F(SafeFile, ReadRefusesLinksFifosDevicesAndOversizedFiles) {
  std::string err;
  fs::create_symlink(outside_, dir_ / "session.json");
  EXPECT_FALSE(c3::app::read_regular_file((dir_ / "session.json").string(), 1000, &err));
  EXPECT_NE(err.find("symlink"), std::string::npos) << err;
  ASSERT_EQ(::mkfifo((dir_ / "telemetry.csv").c_str(), 0600), 0);
  // Must not block: the open is non-blocking and the FIFO is refused before any read.
  EXPECT_FALSE(c3::app::read_regular_file((dir_ / "telemetry.csv").string(), 1000, &err));
  EXPECT_NE(err.find("FIFO"), std::string::npos) << err;
  EXPECT_FALSE(c3::app::read_regular_file("/dev/zero", 1000, &err));
  EXPECT_NE(err.find("device"), std::string::npos) << err;
  EXPECT_FALSE(c3::app::read_regular_file(outside_.string(), 3, &err));
  EXPECT_NE(err.find("more than the 3 allowed"), std::string::npos) << err;
  EXPECT_FALSE(c3::app::read_regular_file(dir_.string(), 1000, &err));
  EXPECT_EQ(c3::app::read_regular_file(outside_.string(), 10, &err),
            std::optional<std::string>("untouched\n"));
}

TEST_F(SafeFile, PlainFileNames) {
  EXPECT_TRUE(c3::app::is_plain_file_name("telemetry.csv"));
  for (const char* bad : {"", ".", "..", "../../etc/passwd", "/etc/passwd", "a/b", "a\nb"}) {
    EXPECT_FALSE(c3::app::is_plain_file_name(bad)) << bad;
  }
}

TEST_F(SafeFile, MakeEmptyDirRefusesAFolderWithFilesAndALink) {
  EXPECT_EQ(c3::app::make_empty_dir((dir_ / "a" / "b").string()), std::nullopt);
  EXPECT_EQ(c3::app::make_empty_dir((dir_ / "a" / "b/").string()), std::nullopt);  // empty: ok
  const auto e = c3::app::make_empty_dir((dir_ / "a").string());
  ASSERT_NE(e, std::nullopt);
  EXPECT_NE(e->find("not empty"), std::string::npos) << *e;
  fs::create_symlink(dir_ / "a" / "b", dir_ / "link");
  EXPECT_NE(c3::app::make_empty_dir((dir_ / "link").string()), std::nullopt);
  EXPECT_NE(c3::app::make_empty_dir((dir_ / "link/").string()), std::nullopt);
  EXPECT_NE(c3::app::make_empty_dir(outside_.string()), std::nullopt);
}

}  // namespace
