-- APPEND: one event of a job's log, and fields (RedisJobStore.append); after append_fn.lua.
-- KEYS: [1] the job's hash, [2] its events (stream).
-- ARGV: [1] event, [2] data (JSON), [3] '1' if final, [4] the byte cap, [5..] fields.
-- Returns: the event's number, or 0 if it was not appended.

return append(KEYS[1], KEYS[2], ARGV[1], ARGV[2], ARGV[3] == '1', ARGV[4], 5)
