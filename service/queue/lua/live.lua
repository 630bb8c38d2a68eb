-- LIVE: the heartbeats of live nodes (RedisQueue.live_workers); after live_fn.lua.
-- KEYS: [1] the set of nodes (zset).
-- ARGV: [1] the prefix of node keys.
-- Returns: the live nodes' beats (JSON strings, nil for one just expired).

return live(KEYS[1], ARGV[1])
