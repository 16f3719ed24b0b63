// Reading Chat Completions replies as servers actually send them, and assembling the
// context of each request (system prompt, session facts, notebook, last K whole turns).
#include <cctype>

#include "appl/agent/llm.h"
#include "appl/core/error.h"
#include "appl/core/hash.h"

namespace appl::agent {
using nlohmann::json;

namespace {

std::string SynthId(int request_index, size_t k) {
  return "call_" + std::to_string(request_index) + "_" + std::to_string(k);
}

bool Blank(const std::string& s) {
  for (unsigned char c : s)
    if (!std::isspace(c)) return false;
  return true;
}

// Fills arguments_text / arguments / parse_error from whatever the server put there.
void ReadArguments(const json* value, ChatToolCall& call) {
  if (value == nullptr || value->is_null()) {
    call.arguments_text = "{}";
    call.arguments = json::object();
    return;
  }
  if (value->is_string()) {
    call.arguments_text = value->get<std::string>();
    if (Blank(call.arguments_text)) {  // some servers send "" for a call without arguments
      call.arguments = json::object();
      return;
    }
    try {
      call.arguments = json::parse(call.arguments_text);
    } catch (const json::parse_error& e) {
      call.parse_error = e.what();
    }
    return;
  }
  call.arguments_text = value->dump();
  call.arguments = *value;
  call.arguments_were_object = value->is_object();
}

// One call object: {"id", "type", "function": {"name", "arguments"}}, or the flattened
// {"name", "arguments"} some servers send.
ChatToolCall ReadCall(const json& tc, int request_index, size_t k) {
  ChatToolCall call;
  const json& fn = tc.contains("function") && tc.at("function").is_object() ? tc.at("function") : tc;
  if (tc.contains("id") && tc.at("id").is_string() && !tc.at("id").get<std::string>().empty()) {
    call.id = tc.at("id").get<std::string>();
  } else {
    call.id = SynthId(request_index, k);
    call.id_synthesized = true;
  }
  if (fn.contains("name") && fn.at("name").is_string()) call.name = fn.at("name").get<std::string>();
  const json* args = nullptr;
  for (const char* key : {"arguments", "parameters", "args"})
    if (fn.contains(key)) {
      args = &fn.at(key);
      break;
    }
  ReadArguments(args, call);
  return call;
}

std::string ContentText(const json& content) {
  if (content.is_string()) return content.get<std::string>();
  std::string out;
  if (content.is_array())  // [{type: text, text: ...}, ...]
    for (const auto& part : content)
      if (part.is_object() && part.contains("text") && part.at("text").is_string()) out += part.at("text").get<std::string>();
  return out;
}

// The JSON texts a message might hold calls in: <tool_call> tags (the Hermes/Qwen chat
// templates), text after a [TOOL_CALLS] marker (Mistral's), fenced blocks, else the
// whole text.
std::vector<std::string> JsonCandidates(const std::string& content) {
  std::vector<std::string> out;
  const std::string open = "<tool_call>", close = "</tool_call>";
  for (size_t pos = content.find(open); pos != std::string::npos; pos = content.find(open, pos)) {
    const size_t start = pos + open.size();
    const size_t end = content.find(close, start);
    out.push_back(content.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) break;
    pos = end + close.size();
  }
  if (!out.empty()) return out;
  const size_t marker = content.find("[TOOL_CALLS]");
  if (marker != std::string::npos) return {content.substr(marker + 12)};
  size_t pos = 0;
  while ((pos = content.find("```", pos)) != std::string::npos) {
    size_t start = content.find('\n', pos);
    if (start == std::string::npos) break;
    const std::string tag = content.substr(pos + 3, start - pos - 3);
    const size_t end = content.find("```", start + 1);
    if (end == std::string::npos) break;
    std::string t = tag;
    while (!t.empty() && std::isspace(static_cast<unsigned char>(t.back()))) t.pop_back();
    if (t.empty() || t == "json" || t == "JSON" || t == "tool_call" || t == "tool")
      out.push_back(content.substr(start + 1, end - start - 1));
    pos = end + 3;
  }
  if (out.empty()) {
    size_t b = 0;
    while (b < content.size() && std::isspace(static_cast<unsigned char>(content[b]))) ++b;
    if (b < content.size() && (content[b] == '{' || content[b] == '[')) out.push_back(content.substr(b));
  }
  return out;
}

}  // namespace

std::vector<ChatToolCall> ExtractEmbeddedToolCalls(const std::string& content, int request_index) {
  std::vector<ChatToolCall> calls;
  for (const std::string& text : JsonCandidates(content)) {
    json v;
    try {
      v = json::parse(text);
    } catch (const json::parse_error&) {
      continue;
    }
    std::vector<json> items;
    if (v.is_object() && v.contains("tool_calls") && v.at("tool_calls").is_array()) {
      for (const auto& item : v.at("tool_calls")) items.push_back(item);
    } else if (v.is_array()) {
      for (const auto& item : v) items.push_back(item);
    } else {
      items.push_back(v);
    }
    for (const auto& item : items) {
      if (!item.is_object()) continue;
      const json& fn = item.contains("function") && item.at("function").is_object() ? item.at("function") : item;
      if (!fn.contains("name") || !fn.at("name").is_string()) continue;
      calls.push_back(ReadCall(item, request_index, calls.size()));
    }
  }
  return calls;
}

ChatReply ParseChatReply(const json& body, int request_index) {
  APPL_CHECK(body.is_object(), "llm response: expected a JSON object, got ", std::string(body.type_name()));
  if (body.contains("error") && !body.contains("choices"))
    throw Error("llm response: the server reported an error: " + body.at("error").dump().substr(0, 400));
  APPL_CHECK(body.contains("choices") && body.at("choices").is_array() && !body.at("choices").empty(),
             "llm response field 'choices': expected a non-empty array");
  const json& choice = body.at("choices")[0];
  APPL_CHECK(choice.is_object() && choice.contains("message") && choice.at("message").is_object(),
             "llm response field 'choices[0].message': expected an object");
  const json& msg = choice.at("message");
  ChatReply reply;
  reply.raw_message = msg;
  if (choice.contains("finish_reason") && choice.at("finish_reason").is_string())
    reply.finish_reason = choice.at("finish_reason").get<std::string>();
  if (msg.contains("content")) reply.content = ContentText(msg.at("content"));
  if (msg.contains("tool_calls") && msg.at("tool_calls").is_array()) {
    for (const auto& tc : msg.at("tool_calls"))
      if (tc.is_object()) reply.tool_calls.push_back(ReadCall(tc, request_index, reply.tool_calls.size()));
  } else if (msg.contains("function_call") && msg.at("function_call").is_object()) {
    reply.tool_calls.push_back(ReadCall(msg.at("function_call"), request_index, 0));  // the legacy single call
  }
  if (reply.tool_calls.empty() && !reply.content.empty()) {
    reply.tool_calls = ExtractEmbeddedToolCalls(reply.content, request_index);
    reply.embedded_calls = !reply.tool_calls.empty();
  }
  if (body.contains("usage") && body.at("usage").is_object()) {
    const json& u = body.at("usage");
    if (u.contains("prompt_tokens") && u.at("prompt_tokens").is_number_integer())
      reply.prompt_tokens = u.at("prompt_tokens").get<int64_t>();
    if (u.contains("completion_tokens") && u.at("completion_tokens").is_number_integer())
      reply.completion_tokens = u.at("completion_tokens").get<int64_t>();
  }
  return reply;
}

std::string RequestSha256(const json& body) { return Sha256Hex(body.dump()); }

size_t ChatTurn::Chars() const {
  size_t n = assistant.dump().size();
  for (const auto& r : replies) n += r.dump().size();
  return n;
}

std::vector<json> AssembleContext(const std::string& system_prompt, const std::string& facts,
                                  const std::string& notebook, const std::vector<ChatTurn>& turns, int k,
                                  size_t max_chars, int* dropped) {
  // Newest first, whole turns only, at most k of them, within max_chars (the newest turn
  // always goes, however long it is: without it the model cannot see its last results).
  size_t used = system_prompt.size() + facts.size() + notebook.size();
  size_t first = turns.size();
  while (first > 0 && static_cast<int>(turns.size() - first) < k) {
    const size_t c = turns[first - 1].Chars();
    if (first != turns.size() && used + c > max_chars) break;
    used += c;
    --first;
  }
  const int left_out = static_cast<int>(first);
  if (dropped != nullptr) *dropped = left_out;

  std::string user = facts;
  user += "\n\n## Notebook\n";
  user += notebook.empty() ? "(empty: record what you learn with write_notes; older turns are dropped from the "
                             "conversation, the notebook is not)"
                           : notebook;
  if (left_out > 0)
    user += "\n\n(" + std::to_string(left_out) + " earlier turn" + (left_out == 1 ? " was" : "s were") +
            " left out of this conversation to keep it short; their effects are in the session state.)";
  std::vector<json> messages = {{{"role", "system"}, {"content", system_prompt}}, {{"role", "user"}, {"content", user}}};
  for (size_t i = first; i < turns.size(); ++i) {
    messages.push_back(turns[i].assistant);
    for (const auto& r : turns[i].replies) messages.push_back(r);
  }
  return messages;
}

}  // namespace appl::agent
