// What a training run's data looked like, so that `pvm train --resume` can tell that a video or an
// image folder in the snapshot's data list was replaced or edited since the snapshot was written: a
// resume continues the frame sequence at the frame it reached, which is the same run only on the same
// data (docs/cli.md, "Resuming").
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace pvm {

// One entry per data path, in order: a file's size and a hash of its first and last 64 KiB; a folder's
// number of frame, video, archive and label files (recursively; symbolic links to folders are not
// followed), their total size and a hash of their relative names and sizes, and (rules 4) of the
// whole content of its label files (.txt .csv .json: an edit of the same size, such as labels reordered, is
// seen); a camera nothing. Files
// under `exclude_dir` (the run's own --out folder, which a run writes into) are left out. Plus the
// number of frames in one cycle of the data (0: not known, e.g. a camera). Never throws for an
// unreadable path: what cannot be read is recorded as such.
nlohmann::json data_fingerprint(const std::vector<std::string>& paths, int64_t frames_per_cycle,
                                const std::string& exclude_dir = "", int rules = 4);

// The fingerprint of the data as it is now, by the rules `before` was made with where pvm still knows
// them (2, 3 and 4), so that data_fingerprint_change compares like with like; by the current rules
// otherwise.
nlohmann::json data_fingerprint_as(const nlohmann::json& before, const std::vector<std::string>& paths,
                                   int64_t frames_per_cycle, const std::string& exclude_dir = "");

// "" when `now` describes the same data as `before`; otherwise what changed, naming the data path
// ("'clip.avi': 1204 KB now, 988 KB when the snapshot was written"). `paths` are the entries' paths.
std::string data_fingerprint_change(const nlohmann::json& before, const nlohmann::json& now,
                                    const std::vector<std::string>& paths);

// Whether `j` has the shape data_fingerprint() writes (snapshot validation).
bool is_data_fingerprint(const nlohmann::json& j);

}  // namespace pvm
