// Small POSIX file helpers shared by the driver's writers: every file a reader may see while it
// is being produced is written to `<path>.tmp` and renamed into place, so readers see either the
// old file or the whole new one, never a part.
#pragma once

#include <string>

namespace perceptfoam {

// Reads a whole file. Throws std::runtime_error("<path>: cannot open <what> (<errno text>)").
std::string readWholeFile(const std::string& path, const std::string& what = "file");

// Writes `contents` to `<path>.tmp`, fsyncs it, renames it to `path` and fsyncs the folder.
// Throws std::runtime_error naming the path and the system error (e.g. "No space left on
// device"); the temporary file is removed on failure.
void writeFileAtomically(const std::string& path, const std::string& contents);

// A checkpoint's rotation: `contents` go to `<path>.tmp` (fsynced) first; only then does an
// existing `path` become `previous` (replacing it) and the new file `path`. A failed write (disk
// full) leaves `path` and `previous` as they were and no temporary file; a kill between the two
// renames leaves `previous` (the last good file) and the complete `<path>.tmp`.
void writeFileRotating(const std::string& path, const std::string& previous,
                       const std::string& contents);

// fsync of an existing file or folder by path (errors are reported as std::runtime_error).
void syncPath(const std::string& path);

// The folder part of a path ("." when there is none).
std::string parentFolder(const std::string& path);

// Text of errno, e.g. "No such file or directory".
std::string systemErrorText(int errorNumber);

// Writes all of `text` to the open descriptor (retrying short writes and EINTR); returns 0, or
// the errno of the failed write (e.g. ENOSPC).
int writeAllToFd(int fd, const std::string& text);

}  // namespace perceptfoam
