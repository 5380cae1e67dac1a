#include "driver/core/file_util.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace perceptfoam {

std::string systemErrorText(int errorNumber) { return std::strerror(errorNumber); }

std::string readWholeFile(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    int error = errno;
    throw std::runtime_error(path + ": cannot open " + what + " (" + systemErrorText(error) + ")");
  }
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string parentFolder(const std::string& path) {
  auto slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

void syncPath(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    throw std::runtime_error(path + ": cannot open for fsync (" + systemErrorText(errno) + ")");
  }
  int result = ::fsync(fd);
  int error = errno;
  ::close(fd);
  // Some file systems refuse fsync on folders (EINVAL); the rename is still atomic there.
  if (result != 0 && error != EINVAL) {
    throw std::runtime_error(path + ": fsync failed (" + systemErrorText(error) + ")");
  }
}

namespace {

// Writes and fsyncs `<path>.tmp`; removes it and throws on failure. Returns its name.
std::string writeTemporary(const std::string& path, const std::string& contents) {
  const std::string temporary = path + ".tmp";
  int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    throw std::runtime_error(temporary + ": cannot create (" + systemErrorText(errno) + ")");
  }
  auto fail = [&](const std::string& step) {
    int error = errno;
    ::close(fd);
    ::unlink(temporary.c_str());
    throw std::runtime_error(temporary + ": " + step + " failed (" + systemErrorText(error) + ")");
  };
  size_t written = 0;
  while (written < contents.size()) {
    ssize_t n = ::write(fd, contents.data() + written, contents.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) fail("write");
    written += size_t(n);
  }
  if (::fsync(fd) != 0) fail("fsync");
  if (::close(fd) != 0) {
    int error = errno;
    ::unlink(temporary.c_str());
    throw std::runtime_error(temporary + ": close failed (" + systemErrorText(error) + ")");
  }
  return temporary;
}

void renameIntoPlace(const std::string& temporary, const std::string& path) {
  if (::rename(temporary.c_str(), path.c_str()) != 0) {
    int error = errno;
    ::unlink(temporary.c_str());
    throw std::runtime_error(path + ": cannot rename " + temporary + " into place (" +
                             systemErrorText(error) + ")");
  }
}

}  // namespace

void writeFileAtomically(const std::string& path, const std::string& contents) {
  renameIntoPlace(writeTemporary(path, contents), path);
  syncPath(parentFolder(path));
}

void writeFileRotating(const std::string& path, const std::string& previous,
                       const std::string& contents) {
  const std::string temporary = writeTemporary(path, contents);
  if (::rename(path.c_str(), previous.c_str()) != 0 && errno != ENOENT) {
    int error = errno;
    ::unlink(temporary.c_str());
    throw std::runtime_error(path + ": cannot rename it to " + previous + " (" +
                             systemErrorText(error) + ")");
  }
  renameIntoPlace(temporary, path);
  syncPath(parentFolder(path));
}

int writeAllToFd(int fd, const std::string& text) {
  size_t written = 0;
  while (written < text.size()) {
    const ssize_t n = ::write(fd, text.data() + written, text.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return errno;
    written += size_t(n);
  }
  return 0;
}

}  // namespace perceptfoam
