-- WITHDRAW: take a waiting job out of its client's line (RedisQueue.withdraw).
-- Tells the room channel, as a take does: the job's place is free.
-- KEYS[1..9]: lines.lua's.
-- ARGV: [1] line prefix, [2] job, [3] client, [4] the room channel.
-- Returns: 1 if the job was waiting, else 0.

if redis.call('ZREM', line_of(ARGV[3]), ARGV[2]) == 0 then return 0 end
redis.call('ZREM', waiting, ARGV[2])
redis.call('HDEL', work, ARGV[2])
relist(ARGV[3])
ring(false)
redis.call('PUBLISH', ARGV[4], ARGV[2])
return 1
