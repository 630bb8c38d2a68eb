-- TAKE: claim a job for a node (RedisQueue.take); after lines.lua, take_fn.lua.
-- KEYS[1..9]: lines.lua's.
-- ARGV: [1] line prefix, [2] node, [3] lease seconds, [4] the room channel.
-- Returns: {job, client, token, 1 if a takeover else 0}, or false (nil) if nothing waits.

return take(ARGV[2], ARGV[3], ARGV[4])
