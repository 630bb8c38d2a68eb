-- KEEP: renew the leases of the claims a node still holds (RedisQueue.keep).
-- A claim another node took over stays with it.
-- KEYS[1..9]: lines.lua's.
-- ARGV: [1] line prefix, [2] node, [3] lease seconds, [4..] the node's tokens.
-- Returns: 1.

local node, lease = ARGV[2], now() + tonumber(ARGV[3])
for i = 4, #ARGV do
  local raw = redis.call('HGET', held, ARGV[i])
  if raw and cjson.decode(raw).node == node then
    redis.call('ZADD', claims, 'XX', lease, ARGV[i])
  end
end
return 1
