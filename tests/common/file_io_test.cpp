// write_file_atomically: the new bytes or the old file, never a mix, and errors that name the
// file; read_file: every byte back, or nullopt with errno for a file that cannot be read.
#include "l2f/file_io.hpp"

#include <cerrno>

#include <gtest/gtest.h>

#include <filesystem>

#include "../support/child_process.hpp"
#include "../support/error_of.hpp"
#include "../support/file_bytes.hpp"

namespace l2f {
namespace {

TEST(AtomicFile, WritesReplacesAndLeavesNoTemporary) {
  const std::string dir = test::scratch_directory("l2f-atomic-file-test");
  const std::string path = dir + "/out.json";
  write_file_atomically(path, "first");
  EXPECT_EQ(test::read_bytes(path), "first");
  const std::string big(3 << 20, 'x');  // more than one write() may take
  write_file_atomically(path, big, /*durable=*/false);
  EXPECT_EQ(test::read_bytes(path).size(), big.size());
  write_file_atomically(path, "");
  EXPECT_EQ(test::read_bytes(path), "");
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
}

TEST(AtomicFile, AFailedWriteKeepsTheOldFileAndNamesThePath) {
  const std::string dir = test::scratch_directory("l2f-atomic-file-fail-test");
  const std::string path = dir + "/kept.txt";
  write_file_atomically(path, "old content");
  // The temporary's name is taken by a directory: the write cannot start.
  std::filesystem::create_directory(path + ".tmp");
  const std::string error = test::error_of<AtomicWriteError>([&] { write_file_atomically(path, "new"); });
  EXPECT_NE(error.find(path + ".tmp"), std::string::npos) << error;
  EXPECT_EQ(test::read_bytes(path), "old content");
  std::filesystem::remove(path + ".tmp");
  // A folder that does not exist.
  const std::string missing = dir + "/no/such/folder/file";
  EXPECT_NE(test::error_of<AtomicWriteError>([&] { write_file_atomically(missing, "x"); }).find(missing),
            std::string::npos);
}

TEST(FileIo, ReadFileReturnsEveryByteOrNulloptWithErrno) {
  const std::string dir = test::scratch_directory("l2f-read-file-test");
  std::string bytes(200000, '\0');  // more than one read(), NUL bytes included
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>(i * 7);
  write_file_atomically(dir + "/data.bin", bytes, /*durable=*/false);
  const auto read = read_file(dir + "/data.bin");
  ASSERT_TRUE(read.has_value());
  EXPECT_EQ(*read, bytes) << "read_file of " << bytes.size() << " bytes";
  write_file_atomically(dir + "/empty", "", /*durable=*/false);
  EXPECT_EQ(read_file(dir + "/empty"), std::optional<std::string>(""));
  errno = 0;
  EXPECT_FALSE(read_file(dir + "/missing").has_value());
  EXPECT_EQ(errno, ENOENT) << "errno after reading a missing file";
  EXPECT_FALSE(read_file(dir).has_value()) << "a directory read as a file";
}

}  // namespace
}  // namespace l2f
