#include "request_limits.h"

#include <algorithm>
#include <utility>
#include <vector>

#include "shown.h"
#include "sltune/v1/field_limits.pb.h"

namespace sltune::server {
namespace {

using google::protobuf::FieldDescriptor;
using google::protobuf::Message;
using google::protobuf::Reflection;

bool IsIdCharacter(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
         c == '_' || c == '.';
}

std::size_t MaxBytesOf(const FieldDescriptor& field) {
  const std::uint32_t stated = field.options().GetExtension(v1::max_bytes);
  return stated > 0 ? stated : kDefaultMaxStringBytes;
}

core::Status CheckString(const FieldDescriptor& field, const std::string& path,
                         const std::string& value) {
  // An id's own rule bounds its length (and says more than a byte count).
  if (field.options().GetExtension(v1::id))
    return value.empty() ? core::Status::Ok() : CheckIdFormat(path, value);
  const std::size_t limit = MaxBytesOf(field);
  if (value.size() > limit)
    return core::InvalidArgument(path + ": at most " + std::to_string(limit) + " bytes, got " +
                                 std::to_string(value.size()));
  return core::Status::Ok();
}

std::string ElementPath(const std::string& path, int index) {
  return path + "[" + std::to_string(index) + "]";
}

}  // namespace

core::Status CheckIdFormat(const std::string& field, std::string_view id) {
  const bool well_formed = !id.empty() && id.size() <= kMaxIdBytes && id.front() != '.' &&
                           std::all_of(id.begin(), id.end(), IsIdCharacter);
  if (well_formed) return core::Status::Ok();
  return core::InvalidArgument(field + ": must be an id of 1 to " + std::to_string(kMaxIdBytes) +
                               " letters, digits, '-', '_' or '.' not starting with '.' (e.g. "
                               "\"s-20260101-120000-ab12\"), got " +
                               Shown(id));
}

core::Status CheckRequestStrings(const Message& request) {
  // (message, its path); an explicit stack: no recursion over client data.
  std::vector<std::pair<const Message*, std::string>> pending{{&request, ""}};
  std::vector<const FieldDescriptor*> fields;
  while (!pending.empty()) {
    const auto [message, prefix] = std::move(pending.back());
    pending.pop_back();
    const Reflection& reflection = *message->GetReflection();
    fields.clear();
    reflection.ListFields(*message, &fields);  // set fields only
    for (const FieldDescriptor* field : fields) {
      const std::string path = prefix.empty() ? field->name() : prefix + "." + field->name();
      if (field->type() == FieldDescriptor::TYPE_STRING) {
        if (field->is_repeated()) {
          for (int i = 0; i < reflection.FieldSize(*message, field); ++i)
            SLTUNE_RETURN_IF_ERROR(CheckString(*field, ElementPath(path, i),
                                               reflection.GetRepeatedString(*message, field, i)));
        } else {
          SLTUNE_RETURN_IF_ERROR(CheckString(*field, path, reflection.GetString(*message, field)));
        }
      } else if (field->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) {
        if (field->is_repeated()) {
          for (int i = 0; i < reflection.FieldSize(*message, field); ++i)
            pending.emplace_back(&reflection.GetRepeatedMessage(*message, field, i),
                                 ElementPath(path, i));
        } else {
          pending.emplace_back(&reflection.GetMessage(*message, field), path);
        }
      }
    }
  }
  return core::Status::Ok();
}

}  // namespace sltune::server
