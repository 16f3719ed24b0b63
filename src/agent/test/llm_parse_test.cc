// The LLM designer's pieces that need no server: the tolerant reader of Chat Completions
// replies, context assembly, reading the API key, and the designer backend's options.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdlib>
#include <filesystem>

#include "appl/agent/backend.h"
#include "appl/agent/llm.h"
#include "appl/core/atomic_file.h"
#include "appl/core/error.h"
#include "llm_wire.h"

namespace appl::agent {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using llm_testing::Completion;
using llm_testing::ExpectPaired;

const char* kKey = "sk-appl-test-3f9c2e7d51a0";

TEST(LlmParse, ToleratesServerDeviations) {
  // Arguments as an object, no id, finish_reason "stop".
  json body = Completion({{"role", "assistant"},
                          {"tool_calls", {{{"type", "function"}, {"function", {{"name", "submit"}, {"arguments", {{"candidate", "A1"}}}}}}}}},
                         "stop");
  ChatReply r = ParseChatReply(body, 4);
  ASSERT_EQ(r.tool_calls.size(), 1u);
  EXPECT_EQ(r.tool_calls[0].id, "call_4_0");
  EXPECT_TRUE(r.tool_calls[0].id_synthesized);
  EXPECT_TRUE(r.tool_calls[0].arguments_were_object);
  EXPECT_EQ(*r.tool_calls[0].arguments, (json{{"candidate", "A1"}}));
  EXPECT_EQ(r.tool_calls[0].arguments_text, R"({"candidate":"A1"})");
  EXPECT_EQ(r.finish_reason, "stop");
  EXPECT_EQ(r.prompt_tokens, 1000);
  // The legacy single function_call.
  r = ParseChatReply(Completion({{"role", "assistant"},
                                 {"content", nullptr},
                                 {"function_call", {{"name", "read_bundle"}, {"arguments", ""}}}},
                                "function_call"),
                     0);
  ASSERT_EQ(r.tool_calls.size(), 1u);
  EXPECT_EQ(r.tool_calls[0].name, "read_bundle");
  EXPECT_EQ(*r.tool_calls[0].arguments, json::object());
  // Broken JSON arguments are reported, not guessed.
  r = ParseChatReply(Completion({{"role", "assistant"},
                                 {"tool_calls", {{{"id", "x"}, {"function", {{"name", "submit"}, {"arguments", "{\"candidate\": A1}"}}}}}}}),
                     0);
  ASSERT_EQ(r.tool_calls.size(), 1u);
  EXPECT_FALSE(r.tool_calls[0].arguments.has_value());
  EXPECT_FALSE(r.tool_calls[0].parse_error.empty());
  // Content parts and embedded calls: a list in a fenced block, "parameters" as the key.
  r = ParseChatReply(
      Completion({{"role", "assistant"},
                  {"content",
                   {{{"type", "text"},
                     {"text", "Plan:\n```json\n[{\"name\": \"read_bundle\", \"parameters\": {}}, {\"name\": \"submit\", "
                              "\"arguments\": \"{\\\"candidate\\\": \\\"A1\\\"}\"}]\n```\n"}}}}},
                 "stop"),
      2);
  EXPECT_TRUE(r.embedded_calls);
  ASSERT_EQ(r.tool_calls.size(), 2u);
  EXPECT_EQ(r.tool_calls[0].name, "read_bundle");
  EXPECT_EQ(r.tool_calls[1].id, "call_2_1");
  EXPECT_EQ(*r.tool_calls[1].arguments, (json{{"candidate", "A1"}}));
  // A bare JSON object as the whole content, in the {"tool_calls": [...]} form.
  EXPECT_EQ(ExtractEmbeddedToolCalls(R"({"tool_calls": [{"function": {"name": "session_status", "arguments": {}}}]})", 0)
                .size(),
            1u);
  // Chat templates that print calls as text: Hermes/Qwen tags, Mistral's marker.
  const auto tagged = ExtractEmbeddedToolCalls(
      "<tool_call>\n{\"name\": \"read_bundle\", \"arguments\": {}}\n</tool_call>\n"
      "<tool_call>\n{\"name\": \"submit\", \"arguments\": {\"candidate\": \"A2\"}}\n</tool_call>",
      3);
  ASSERT_EQ(tagged.size(), 2u);
  EXPECT_EQ(tagged[1].name, "submit");
  EXPECT_EQ(tagged[1].id, "call_3_1");
  EXPECT_EQ(*tagged[1].arguments, (json{{"candidate", "A2"}}));
  const auto mistral =
      ExtractEmbeddedToolCalls("[TOOL_CALLS] [{\"name\": \"session_status\", \"arguments\": {}}]", 0);
  ASSERT_EQ(mistral.size(), 1u);
  EXPECT_EQ(mistral[0].name, "session_status");
  // Prose is not a call.
  EXPECT_TRUE(ExtractEmbeddedToolCalls("The handle moves {roughly} with the cabinet.", 0).empty());
  r = ParseChatReply(Completion({{"role", "assistant"}, {"content", "no tools today"}}, "stop"), 0);
  EXPECT_TRUE(r.tool_calls.empty());
  EXPECT_FALSE(r.embedded_calls);
  // A body without choices is an error naming the field.
  try {
    ParseChatReply(json{{"object", "chat.completion"}}, 0);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'choices'"), std::string::npos) << e.what();
  }
}

TEST(LlmContext, KeepsPromptNotebookAndWholeRecentTurns) {
  std::vector<ChatTurn> turns;
  for (int i = 0; i < 6; ++i) {
    ChatTurn t;
    t.assistant = {{"role", "assistant"},
                   {"content", nullptr},
                   {"tool_calls", {{{"id", "a" + std::to_string(i)}, {"type", "function"}, {"function", {{"name", "x"}, {"arguments", "{}"}}}},
                                   {{"id", "b" + std::to_string(i)}, {"type", "function"}, {"function", {{"name", "y"}, {"arguments", "{}"}}}}}}};
    t.replies = {{{"role", "tool"}, {"tool_call_id", "a" + std::to_string(i)}, {"content", std::string(100, 'r')}},
                 {{"role", "tool"}, {"tool_call_id", "b" + std::to_string(i)}, {"content", "ok"}}};
    turns.push_back(t);
  }
  int dropped = -1;
  std::vector<json> m = AssembleContext("SYSTEM", "FACTS", "NOTES", turns, 4, 1000000, &dropped);
  EXPECT_EQ(dropped, 2);
  ASSERT_EQ(m.size(), 2u + 4 * 3);
  EXPECT_EQ(m[0].at("content"), "SYSTEM");
  const std::string user = m[1].at("content").get<std::string>();
  EXPECT_NE(user.find("FACTS"), std::string::npos);
  EXPECT_NE(user.find("NOTES"), std::string::npos);
  EXPECT_NE(user.find("2 earlier turns were left out"), std::string::npos);
  EXPECT_EQ(m[2].at("tool_calls")[0].at("id"), "a2");
  ExpectPaired(json(m));
  // A character cap drops whole turns too, but never the newest.
  const size_t one = turns[0].Chars();
  m = AssembleContext("SYSTEM", "FACTS", "NOTES", turns, 10, 20 + 2 * one, &dropped);
  EXPECT_EQ(dropped, 4);
  ExpectPaired(json(m));
  m = AssembleContext("SYSTEM", "FACTS", "", turns, 10, 1, &dropped);
  EXPECT_EQ(dropped, 5);
  EXPECT_EQ(m.size(), 2u + 3);
  EXPECT_EQ(m[2].at("tool_calls")[0].at("id"), "a5");
}

TEST(LlmKey, FromFileOrEnvironment) {
  const fs::path dir = fs::temp_directory_path() / ("appl_llm_key_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  WriteFileAtomic(dir / "key", std::string("  ") + kKey + "\n");
  EXPECT_EQ(ReadApiKey(dir / "key"), kKey);
  WriteFileAtomic(dir / "empty", "\n");
  try {
    ReadApiKey(dir / "empty");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("is empty"), std::string::npos);
  }
  EXPECT_THROW(ReadApiKey(dir / "missing"), Error);
  ::setenv("APPL_LLM_API_KEY", "env-key-1", 1);
  EXPECT_EQ(ReadApiKey({}), "env-key-1");
  ::unsetenv("APPL_LLM_API_KEY");
  fs::remove_all(dir);
}

TEST(LlmBackend, OptionsAreValidated) {
  DesignerBackendOptions b;
  EXPECT_NO_THROW(b.Validate());
  EXPECT_EQ(b.SessionDesignerName(), "embedded");
  b.agent = "oracle";
  EXPECT_THROW(b.Validate(), Error);
  b.agent = "llm";
  try {
    b.Validate();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--llm-model"), std::string::npos);
  }
  b.llm.model = "m";
  EXPECT_NO_THROW(b.Validate());
  EXPECT_EQ(b.SessionDesignerName(), "llm:m");
  b.llm.temperature = 3;
  EXPECT_THROW(b.Validate(), Error);
  b.llm.temperature = 0;
  b.llm.base_url = "ftp://x";
  EXPECT_THROW(b.Validate(), Error);
  b.llm.base_url = "http://localhost:8080/v1";
  b.agent = "embedded";
  b.replay = "x.jsonl";
  EXPECT_THROW(b.Validate(), Error);
}

}  // namespace
}  // namespace appl::agent
