// JSON read from files: parsed with a bound on the nesting depth. A value nested tens of thousands of
// levels deep parses (the parser keeps its own stack) but overflows the call stack when it is printed
// or copied, so such a file is refused while it is read, before the tree is built.
#pragma once
#include <nlohmann/json.hpp>

#include <string>

namespace pvm {

constexpr int kMaxJsonDepth = 64;

// A nlohmann::json::exception, so that the callers' handlers of malformed JSON report it.
class JsonTooDeep : public nlohmann::json::exception {
 public:
  JsonTooDeep() : exception(0, "arrays or objects nested more than 64 levels deep") {}
};

// The depth check, for parsers that have a callback of their own.
inline void check_json_depth(int depth, nlohmann::json::parse_event_t event) {
  if ((event == nlohmann::json::parse_event_t::object_start || event == nlohmann::json::parse_event_t::array_start) &&
      depth >= kMaxJsonDepth)
    throw JsonTooDeep();
}

template <class Input>
nlohmann::json parse_json(Input&& in) {
  return nlohmann::json::parse(std::forward<Input>(in), [](int depth, nlohmann::json::parse_event_t event, nlohmann::json&) {
    check_json_depth(depth, event);
    return true;
  });
}

}  // namespace pvm
