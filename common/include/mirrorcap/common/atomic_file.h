#pragma once
// Atomic file output: nothing is ever half-written.
//
// Every writer in MirrorCap writes to "<path>.tmp-<pid>" in the same folder, flushes it to
// disk and renames it over <path>, so a reader (or a crash) sees the old file or the new one,
// never a part. Thread-safety: reentrant (distinct paths may be written concurrently).

#include <filesystem>
#include <functional>
#include <string>

#include <nlohmann/json_fwd.hpp>

namespace mirrorcap {

// Writes `contents` to `path` atomically. Throws InputError naming the path on failure.
void WriteFileAtomic(const std::filesystem::path& path, const std::string& contents);

// Calls `write(tmp_path)` to produce the file under a temporary name, then renames it to
// `path`. The temporary file is removed if `write` throws. Use for writers that need a path
// (cv::imwrite, video writers).
void WriteFileAtomicWith(const std::filesystem::path& path,
                         const std::function<void(const std::filesystem::path& tmp)>& write);

// Writes pretty-printed JSON atomically.
void WriteJsonAtomic(const std::filesystem::path& path, const nlohmann::json& value);

// Reads and parses a JSON file. Throws InputError naming the file (and the parse position).
nlohmann::json ReadJsonFile(const std::filesystem::path& path);

}  // namespace mirrorcap
