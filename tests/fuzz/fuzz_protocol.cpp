// libFuzzer harness (issue 18): the rig protocol's request parser (server
// side) and reply parser (client side) on one arbitrary line each. User
// errors are RequestError, ProtocolError and RigError; anything else
// escaping, or a crash, is a finding.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "storesep/rig/protocol.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  try {
    (void)storesep::rig::protocol::ParseRequest(line);
  } catch (const storesep::rig::protocol::RequestError&) {
  }
  try {
    (void)storesep::rig::protocol::ParseReply(line);
  } catch (const storesep::rig::protocol::ProtocolError&) {
  } catch (const storesep::rig::protocol::RigError&) {
  }
  return 0;
}
